"""The report as one self-contained HTML page, converted from the report's own Markdown.

The Markdown stays the single source of the report's content (tables, headings, config blocks,
image references); this turns the small subset it uses into HTML and embeds every referenced
image as a base64 data URI, so the page opens anywhere, offline, as one file, and never loads
anything from the network.
"""

from __future__ import annotations

import base64
import html
import re
from pathlib import Path

_IMG = re.compile(r"!\[([^\]]*)\]\(([^)\s]+)\)")
_CODE = re.compile(r"`([^`]+)`")
_BOLD = re.compile(r"\*\*([^*]+)\*\*")
_MIME = {".png": "image/png", ".gif": "image/gif", ".jpg": "image/jpeg", ".jpeg": "image/jpeg",
         ".svg": "image/svg+xml"}

STYLE = """
body { font-family: system-ui, -apple-system, "Segoe UI", sans-serif; margin: 1.5em auto;
       max-width: 1400px; padding: 0 1em; color: #1f2328; line-height: 1.45; }
h1 { border-bottom: 2px solid #d0d7de; padding-bottom: .2em; }
h2 { border-bottom: 1px solid #d0d7de; padding-bottom: .15em; margin-top: 1.6em; }
table { border-collapse: collapse; margin: .6em 0 1.2em; font-size: 0.88em; }
th, td { border: 1px solid #d0d7de; padding: 3px 8px; text-align: left; vertical-align: top; }
th { background: #f6f8fa; }
tr:nth-child(even) td { background: #fbfcfd; }
img { max-width: 100%; height: auto; border: 1px solid #eaeef2; margin: .3em 0; }
pre { background: #f6f8fa; padding: .6em; overflow-x: auto; font-size: 0.82em; }
code { background: #f6f8fa; padding: 0 .25em; border-radius: 3px; }
details { margin: .3em 0; }
summary { cursor: pointer; font-weight: 600; }
"""


def data_uri(path: Path) -> str:
    mime = _MIME.get(path.suffix.lower(), "application/octet-stream")
    return f"data:{mime};base64," + base64.b64encode(path.read_bytes()).decode("ascii")


def _inline(text: str, base: Path) -> str:
    """Escape a line of Markdown text and turn its images, code spans and bold into HTML."""
    parts: list[str] = []
    pos = 0
    for m in _IMG.finditer(text):
        parts.append(_spans(text[pos:m.start()]))
        alt, src = m.group(1), m.group(2)
        target = base / src
        uri = data_uri(target) if target.is_file() else src
        parts.append(f'<img alt="{html.escape(alt)}" src="{uri}">')
        pos = m.end()
    parts.append(_spans(text[pos:]))
    return "".join(parts)


def _spans(text: str) -> str:
    out = html.escape(text, quote=False)
    out = _CODE.sub(lambda m: f"<code>{m.group(1)}</code>", out)
    return _BOLD.sub(lambda m: f"<strong>{m.group(1)}</strong>", out)


def _cells(line: str) -> list[str]:
    return [c.strip() for c in line.strip().strip("|").split("|")]


def markdown_to_html(md: str, base: Path, title: str = "gesp-evo report") -> str:
    """The page for ``md``; images are looked up relative to ``base`` and embedded.

    Understands what the report writes: ``#`` headings, pipe tables, fenced code blocks
    (a block whose first line is ``<summary>`` text becomes a collapsible ``<details>``),
    images, inline code, bold, and paragraphs.
    """
    lines = md.splitlines()
    body: list[str] = []
    para: list[str] = []

    def flush() -> None:
        if para:
            body.append("<p>" + " ".join(_inline(x, base) for x in para) + "</p>")
            para.clear()

    i = 0
    while i < len(lines):
        line = lines[i]
        stripped = line.strip()
        if stripped.startswith("```"):
            flush()
            summary = stripped[3:].strip()
            j = i + 1
            block = []
            while j < len(lines) and not lines[j].strip().startswith("```"):
                block.append(lines[j])
                j += 1
            pre = "<pre>" + html.escape("\n".join(block)) + "</pre>"
            if summary and not summary.isidentifier():
                pre = f"<details><summary>{html.escape(summary)}</summary>{pre}</details>"
            body.append(pre)
            i = j + 1
            continue
        m = re.match(r"^(#{1,6})\s+(.*)$", stripped)
        if m:
            flush()
            n = len(m.group(1))
            body.append(f"<h{n}>{_inline(m.group(2), base)}</h{n}>")
        elif stripped.startswith("|"):
            flush()
            rows = []
            while i < len(lines) and lines[i].strip().startswith("|"):
                rows.append(_cells(lines[i]))
                i += 1
            head, rest = rows[0], rows[1:]
            if rest and all(set(c) <= set("-: ") for c in rest[0]):
                rest = rest[1:]
            t = ["<table><thead><tr>" + "".join(f"<th>{_inline(c, base)}</th>" for c in head)
                 + "</tr></thead><tbody>"]
            t += ["<tr>" + "".join(f"<td>{_inline(c, base)}</td>" for c in r) + "</tr>"
                  for r in rest]
            body.append("".join(t) + "</tbody></table>")
            continue
        elif not stripped:
            flush()
        else:
            para.append(stripped)
        i += 1
    flush()
    return ("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
            f"<title>{html.escape(title)}</title><style>{STYLE}</style></head>\n<body>\n"
            + "\n".join(body) + "\n</body></html>\n")


def write_html(md_path: Path, out: Path | None = None) -> Path:
    """Convert a report's Markdown file into the HTML page beside it (``report.html``)."""
    target = out or md_path.with_suffix(".html")
    target.write_text(markdown_to_html(md_path.read_text(), md_path.parent), encoding="utf-8")
    return target

"""The fenced code blocks of a Markdown page and the command lines of a bash block, for the
tests that run a page's examples as printed (the README's, docs/extending.md's)."""

from __future__ import annotations

import re


def fenced_blocks(text: str) -> list[tuple[str, str]]:
    """(language, body) of every fenced block, in order."""
    return re.findall(r"^```(\w*)\n(.*?)^```", text, flags=re.S | re.M)


def shell_lines(body: str) -> list[str]:
    """Command lines of a bash block, trailing ``# comments`` removed."""
    lines = []
    for line in body.splitlines():
        line = re.sub(r"\s+#.*$", "", line).strip()
        if line and not line.startswith("#"):
            lines.append(line)
    return lines

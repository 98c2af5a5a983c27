"""mkdocs hooks: the generated reference pages, and the README's links as site links.

- ``reference/config.md``: every field of the experiment and suite models (type, default,
  bounds, description), read off the pydantic models, so the schema is the one source.
- ``reference/cli.md``: every subcommand and flag, read off ``gesp_evo.cli.build_parser()``.
- ``reference/api/*.md``: one page per subpackage of ``gesp_evo``, each module rendered from its
  docstrings by mkdocstrings.
- A line ``--8<-- "README.md:name"`` in a page includes the README's section ``name`` (between
  its ``<!-- --8<-- [start:name] -->`` and ``[end:name]`` markers), with its ``docs/x.md``
  links as ``x.md``: the README's text is the one copy, the site shows it in place.

``config_page()`` and ``cli_page()`` are plain functions the tests call too.
"""

from __future__ import annotations

import argparse
import pkgutil
import re
import types
import typing
from pathlib import Path
from typing import Any

from pydantic import BaseModel
from pydantic_core import PydanticUndefined

ROOT = Path(__file__).resolve().parents[1]

#: subpackages of gesp_evo that get an API page, in the order of the layers (top to bottom)
API_PACKAGES = ("analysis", "experiment", "evolvers", "controllers", "encodings",
                "environments", "evaluation", "stopping", "errors")


# -- config reference --------------------------------------------------------------------------
def _models_in(annotation: Any) -> list[type[BaseModel]]:
    """The pydantic models an annotation can hold (through unions, lists, dicts, Annotated)."""
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return [annotation]
    out: list[type[BaseModel]] = []
    for arg in typing.get_args(annotation):
        out += _models_in(arg)
    return out


def _type_name(annotation: Any) -> str:
    """A short, readable type: ``int | None``, ``"paper" | "simple"``, ``list[float]``."""
    origin = typing.get_origin(annotation)
    args = typing.get_args(annotation)
    if origin is typing.Annotated:
        return _type_name(args[0])
    if origin is typing.Literal:
        return " | ".join(f'"{a}"' for a in args)
    if origin in (typing.Union, types.UnionType):
        return " | ".join(_type_name(a) for a in args)
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return f"[{annotation.__name__}](#{annotation.__name__.lower()})"
    if origin is not None:
        name = getattr(origin, "__name__", str(origin))
        return f"{name}[{', '.join(_type_name(a) for a in args)}]"
    if annotation is type(None):
        return "None"
    if annotation is typing.Any:
        return "any"
    return getattr(annotation, "__name__", str(annotation))


_BOUNDS = {"gt": ">", "ge": ">=", "lt": "<", "le": "<=", "min_length": "length >=",
           "max_length": "length <="}


def _bounds(field: Any) -> str:
    parts = []
    for meta in field.metadata:
        for attr, sign in _BOUNDS.items():
            value = getattr(meta, attr, None)
            if value is not None:
                parts.append(f"{sign} {value}")
    return ", ".join(parts)


def _default(field: Any) -> str:
    if field.default_factory is not None:
        value = field.default_factory()
    elif field.default is PydanticUndefined:
        return "**required**"
    else:
        value = field.default
    if isinstance(value, BaseModel):
        tag = getattr(value, "type", None)
        return f"`{{type: {tag}}}`" if tag is not None else "(its defaults)"
    return f"`{value!r}`".replace("|", "\\|")


def _cell(text: str) -> str:
    """Text for a table cell: one line, pipes escaped, ``<name>`` shown rather than parsed."""
    return " ".join(text.split()).replace("|", "\\|").replace("<", "&lt;")


def _model_section(model: type[BaseModel]) -> str:
    doc = (model.__doc__ or "").strip()
    if doc.startswith(model.__name__ + "(") or "Usage docs:" in doc:
        doc = ""
    lines = [f"## {model.__name__}", ""]
    if doc:
        lines += [" ".join(doc.split()), ""]
    lines += ["| field | type | default | bounds | description |", "|---|---|---|---|---|"]
    for name, field in model.model_fields.items():
        key = field.alias or name
        lines.append(f"| `{key}` | {_cell(_type_name(field.annotation))} | {_default(field)} | "
                     f"{_cell(_bounds(field))} | {_cell(field.description or '')} |")
    return "\n".join(lines) + "\n"


def config_models() -> list[type[BaseModel]]:
    """Every model an experiment or suite file can hold, outermost first (breadth first)."""
    from gesp_evo.experiment.config import ExperimentConfig, SuiteConfig

    order: list[type[BaseModel]] = []
    queue: list[type[BaseModel]] = [ExperimentConfig, SuiteConfig]
    while queue:
        model = queue.pop(0)
        if model in order:
            continue
        order.append(model)
        for field in model.model_fields.values():
            queue += [m for m in _models_in(field.annotation) if m not in order]
    return order


def config_page() -> str:
    models = config_models()
    head = [
        "# Config reference", "",
        "Every field of an experiment file (`ExperimentConfig`) and a suite file "
        "(`SuiteConfig`), generated from the pydantic models in `gesp_evo.experiment.config`, "
        "which validate the files: the defaults and bounds below are the ones a run uses. A "
        "section with a `type` field is one choice of a tagged union (`task`, `learner`, "
        "`stopper`): its `type` value selects it. Unknown fields are errors. "
        "[Editor schema](schema.md) makes an editor check the same rules as you type.", "",
    ]
    return "\n".join(head) + "\n".join(_model_section(m) for m in models)


# -- CLI reference -----------------------------------------------------------------------------
def _subparsers(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            return dict(action.choices)
    return {}


def _help_of(parser: argparse.ArgumentParser, name: str) -> str:
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for choice in action._choices_actions:
                if choice.dest == name:
                    return choice.help or ""
    return ""


def _arguments_table(parser: argparse.ArgumentParser) -> list[str]:
    rows = ["| argument | help | default |", "|---|---|---|"]
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction | argparse._HelpAction):
            continue
        name = ", ".join(action.option_strings) or action.dest
        if action.option_strings and action.nargs != 0:
            name += f" {action.metavar or action.dest.upper()}"
        if action.choices and not action.option_strings:
            name += " (" + " | ".join(map(str, action.choices)) + ")"
        default = "" if action.default in (None, False, argparse.SUPPRESS) else f"`{action.default}`"
        rows.append(f"| `{name}` | {_cell(action.help or '')} | {default} |")
    return rows if len(rows) > 2 else []


def _command_sections(parser: argparse.ArgumentParser, path: str, level: int) -> list[str]:
    out: list[str] = []
    for name, sub in _subparsers(parser).items():
        full = f"{path} {name}"
        out += [f"{'#' * level} `{full}`", "", _help_of(parser, name), "",
                f"```text\n{sub.format_usage().strip()}\n```", ""]
        out += _arguments_table(sub) + [""]
        out += _command_sections(sub, full, level + 1)
    return out


def cli_page() -> str:
    from gesp_evo.cli import build_parser

    parser = build_parser()
    lines = ["# Command line", "",
             "Generated from `gesp_evo.cli.build_parser()`. A user error (a bad config, a "
             "missing file) prints one line and exits with status 2.", "",
             f"```text\n{parser.format_usage().strip()}\n```", ""]
    lines += _arguments_table(parser) + [""]
    lines += _command_sections(parser, "gesp-evo", 2)
    return "\n".join(lines)


# -- API reference -----------------------------------------------------------------------------
def _modules(name: str) -> list[str]:
    import importlib

    module = importlib.import_module(f"gesp_evo.{name}")
    found = [module.__name__]
    if hasattr(module, "__path__"):
        for info in pkgutil.walk_packages(module.__path__, module.__name__ + "."):
            if not any(part.startswith("_") for part in info.name.split(".")):
                found.append(info.name)
    return found


def api_pages() -> dict[str, str]:
    """``reference/api/<name>.md`` for each package of :data:`API_PACKAGES` that exists."""
    import importlib.util

    pages: dict[str, str] = {}
    index = ["# API reference", "", "Generated from the docstrings, one page per layer of the "
             "package (the top layer first: each imports only the layers below it).", ""]
    for name in API_PACKAGES:
        if importlib.util.find_spec(f"gesp_evo.{name}") is None:
            continue
        body = [f"# gesp_evo.{name}", ""]
        for module in _modules(name):
            body += [f"::: {module}", "    options:", "      heading_level: 2", ""]
        pages[f"reference/api/{name}.md"] = "\n".join(body)
        index.append(f"- [gesp_evo.{name}]({name}.md)")
    pages["reference/api/index.md"] = "\n".join(index) + "\n"
    return pages


# -- mkdocs events -----------------------------------------------------------------------------
def on_files(files: Any, config: Any) -> Any:
    from mkdocs.structure.files import File

    generated = {"reference/config.md": config_page(), "reference/cli.md": cli_page(),
                 **api_pages()}
    for path, content in generated.items():
        files.append(File.generated(config, path, content=content))
    return files


_INCLUDE = re.compile(r'^--8<-- "README\.md:(\w+)"$', re.MULTILINE)
_README_LINK = re.compile(r"\]\(docs/([\w-]+\.md)")


def readme_section(name: str) -> str:
    """The README's text between its ``--8<-- [start:name]`` and ``[end:name]`` markers."""
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    start, end = f"<!-- --8<-- [start:{name}] -->\n", f"<!-- --8<-- [end:{name}] -->"
    if start not in text or end not in text:
        raise KeyError(f"README.md has no section {name!r} (markers {start.strip()} ... {end})")
    return text.split(start, 1)[1].split(end, 1)[0].strip("\n")


def on_page_markdown(markdown: str, page: Any, config: Any, files: Any) -> str:
    """Include README sections (one copy of each text) with their links seen from docs/."""
    return _INCLUDE.sub(lambda m: _README_LINK.sub(r"](\1", readme_section(m.group(1))),
                        markdown)

"""Loading config files: YAML read, ``--set`` overrides applied, relative paths anchored, models
validated; a suite expanded into its grid of experiments.

``load_experiment(path, overrides)`` and ``load_suite(path)`` are the entry points; both raise
``ConfigError`` with a one-line message.
"""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Any

import yaml
from pydantic import ValidationError

from gesp_evo.errors import ConfigError
from gesp_evo.experiment.config.experiment import ExperimentConfig
from gesp_evo.experiment.config.messages import format_error
from gesp_evo.experiment.config.plugins import load_entry_points, load_plugins
from gesp_evo.experiment.config.suite import SuiteConfig


def _read_yaml(path: str | Path) -> dict[str, Any]:
    p = Path(path)
    if p.is_dir():
        raise ConfigError(f"{p}: is a directory, not a config file")
    if not p.is_file():
        raise ConfigError(f"config file not found: {p}")
    try:
        data = yaml.safe_load(p.read_text())
    except UnicodeDecodeError:
        raise ConfigError(f"{p}: not UTF-8 text") from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" (line {mark.line + 1})" if mark is not None else ""
        raise ConfigError(f"{p}: not valid YAML{where}") from None
    if not isinstance(data, dict):
        raise ConfigError(f"{p}: the top level must be a mapping")
    return data




def parse_override(item: str) -> tuple[str, Any]:
    """``a.b=c`` -> ("a.b", c), with c parsed as a YAML scalar (numbers, booleans, lists)."""
    if "=" not in item:
        raise ConfigError(f"--set expects key=value, got {item!r}")
    key, raw = item.split("=", 1)
    key = key.strip()
    if not key:
        raise ConfigError(f"--set expects key=value, got {item!r}")
    try:
        value = yaml.safe_load(raw) if raw.strip() else ""
    except yaml.YAMLError:
        value = raw
    return key, value


def apply_overrides(data: dict[str, Any], overrides: dict[str, Any]) -> dict[str, Any]:
    """Set dotted keys in a nested dict (a copy is returned). A value that is a mapping under a
    key whose current value is a mapping with a different ``type`` replaces it whole."""
    out = copy.deepcopy(data)
    for dotted, value in overrides.items():
        node = out
        parts = dotted.split(".")
        for part in parts[:-1]:
            nxt = node.get(part)
            if not isinstance(nxt, dict):
                nxt = {}
                node[part] = nxt
            node = nxt
        node[parts[-1]] = copy.deepcopy(value)
    return out


def validate_experiment(data: dict[str, Any], source: str) -> ExperimentConfig:
    """The experiment model of ``data``, after importing the plugins it names (``plugins:``)
    and the installed ones (entry points), so their kinds validate; one-line errors."""
    load_entry_points()
    plugins = data.get("plugins", [])
    if not isinstance(plugins, list):
        raise ConfigError(f"{source}: plugins: a list of module names, got {plugins!r}")
    load_plugins(plugins, f"{source}: plugins")
    try:
        return ExperimentConfig.model_validate(data)
    except ValidationError as exc:
        raise ConfigError(format_error(exc, source)) from None


#: Task fields that may name a file (a terrain or arena YAML) rather than a shipped name.
_FILE_FIELDS = ("terrain", "arena")


def anchor_paths(data: dict[str, Any], config_dir: Path) -> dict[str, Any]:
    """Resolve relative file paths in ``task`` against the directory of the config naming them.

    A config that says ``arena: my_arena.yaml`` means the file beside it, whatever directory
    the command runs from. A value is rewritten to an absolute path only when it looks like a
    path (a YAML suffix or a separator) and that file exists beside the config; shipped names
    (``rough_seed4``) and paths relative to the working directory are left as they are.
    """
    task = data.get("task")
    if not isinstance(task, dict):
        return data
    for key in _FILE_FIELDS:
        value = task.get(key)
        if not isinstance(value, str) or not value:
            continue
        p = Path(value)
        if p.is_absolute() or (p.suffix not in (".yaml", ".yml") and len(p.parts) < 2):
            continue
        beside = config_dir / p
        if beside.is_file():
            task[key] = str(beside.resolve())
    return data


def load_experiment(
    path: str | Path, overrides: dict[str, Any] | None = None
) -> tuple[ExperimentConfig, dict[str, Any]]:
    """Read, override and validate an experiment file; returns the model and the raw dict.

    Relative terrain and arena file paths are taken relative to the config file
    (:func:`anchor_paths`)."""
    data = apply_overrides(_read_yaml(path), overrides or {})
    data = anchor_paths(data, Path(path).resolve().parent)
    return validate_experiment(data, str(path)), data


def load_suite(path: str | Path) -> tuple[SuiteConfig, Path]:
    """Read and validate a suite file; returns it and the resolved base experiment path."""
    data = _read_yaml(path)
    try:
        suite = SuiteConfig.model_validate(data)
    except ValidationError as exc:
        raise ConfigError(format_error(exc, str(path))) from None
    base = (Path(path).parent / suite.base).resolve()
    if not base.is_file():
        raise ConfigError(f"{path}: base: experiment file not found: {base}")
    return suite, base


def expand_suite(
    suite: SuiteConfig, base: Path, source: str
) -> list[tuple[str, dict[str, str], ExperimentConfig, dict[str, Any]]]:
    """Every (run name, variant labels, config, raw dict) of the grid, validated up front so a
    bad cell fails before anything runs."""
    base_data = anchor_paths(_read_yaml(base), base.parent)
    suite_dir = Path(source).resolve().parent
    cells: list[list[tuple[str, str, dict[str, Any]]]] = [[]]
    for axis, variants in suite.axes.items():
        if not variants:
            raise ConfigError(f"{source}: axes.{axis}: needs at least one variant")
        cells = [c + [(axis, label, ov)] for c in cells for label, ov in variants.items()]
    runs = []
    for cell in cells:
        labels = {axis: label for axis, label, _ in cell}
        for seed in suite.seeds:
            data = base_data
            for _, _, ov in cell:
                data = apply_overrides(data, ov)
            data = apply_overrides(data, {**suite.set, "seed": seed})
            data = anchor_paths(data, suite_dir)  # paths the suite itself names
            # one directory per run: labels joined, path separators replaced
            name = "__".join(label.replace("/", "-").replace("\\", "-")
                             for label in labels.values()) + f"__seed{seed}"
            data["name"] = name
            cfg = validate_experiment(data, f"{source} [{name}]")
            runs.append((name, labels, cfg, data))
    return runs

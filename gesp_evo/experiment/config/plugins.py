"""Plugins: modules that register stoppers, learners, tasks or genomes, imported before validation.

Found three ways, as pytest and Gymnasium find theirs: a config's top-level ``plugins: [module,
...]``, ``--plugin MODULE`` on the command line, and the entry points of installed packages in
the group ``gesp_evo.plugins`` (each names a module, or a callable called once). A plugin that
cannot be found, or that raises while it is imported, is a one-line ``ConfigError``.
"""

from __future__ import annotations

import importlib
import sys
from collections.abc import Iterable
from importlib.metadata import entry_points

from gesp_evo.errors import ConfigError

#: the entry-point group installed packages declare their plugins in
GROUP = "gesp_evo.plugins"

#: the entry points already loaded in this process (each is loaded once), and the import paths
#: already scanned for them (a path added later, a package installed into it, is scanned anew)
_LOADED: set[str] = set()
_SCANNED: set[tuple[str, ...]] = set()


def load_plugins(modules: Iterable[str], source: str) -> None:
    """Import every module of ``modules`` (what a ``plugins:`` list or ``--plugin`` names).

    Raises:
        ConfigError: a module that is not found or raises on import, as ``source: ...``.
    """
    for name in modules:
        if not isinstance(name, str) or not name.strip():
            raise ConfigError(f"{source}: a plugin is a module name, got {name!r}")
        try:
            importlib.import_module(name)
        except ModuleNotFoundError as exc:
            if exc.name is not None and (name + ".").startswith(exc.name + "."):
                raise ConfigError(f"{source}: no module named {name!r}") from None
            raise ConfigError(f"{source}: {name} raised on import: {_one_line(exc)}") from None
        except ConfigError as exc:
            raise ConfigError(f"{source}: {name}: {exc}") from None
        except Exception as exc:
            raise ConfigError(f"{source}: {name} raised on import: {_one_line(exc)}") from None


def load_entry_points() -> None:
    """Load the plugins installed packages declare (group ``gesp_evo.plugins``), once each."""
    path = tuple(sys.path)
    if path in _SCANNED:  # every config a suite expands validates: scan once per sys.path
        return
    for ep in entry_points(group=GROUP):
        key = f"{ep.name}={ep.value}"
        if key in _LOADED:
            continue
        try:
            loaded = ep.load()
            if callable(loaded):
                loaded()
            _LOADED.add(key)
        except ConfigError as exc:
            raise ConfigError(f"entry point {ep.name!r} ({GROUP}): {exc}") from None
        except Exception as exc:
            raise ConfigError(f"entry point {ep.name!r} ({GROUP}: {ep.value}) raised on "
                              f"import: {_one_line(exc)}") from None
    _SCANNED.add(path)  # only once every entry point loaded: a failure is said again


def _one_line(exc: BaseException) -> str:
    msg = " ".join(str(exc).split())
    return f"{type(exc).__name__}: {msg}" if msg else type(exc).__name__

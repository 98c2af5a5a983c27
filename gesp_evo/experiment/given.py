"""What a run was given from Python (a stopper, a body stopper, a learner): recorded, rebuilt.

An object handed to ``run_experiment`` in place of the config's rule is recorded in the store's
meta as its import path (``module:Class``) and the arguments it was constructed with (a stopper
captures them itself: ``Stopper.constructor_args``), so ``gesp-evo resume`` rebuilds the same
rule and the resumed generations run under it, as Gymnasium's ``RecordConstructorArgs`` lets an
environment be rebuilt. Arguments must be JSON data; an argument that is itself such an object
(the stoppers of an ``AnyOf``) is recorded the same way, nested. A learner is given as a
factory, a class or a ``functools.partial`` of one (the platform passes it the run's ``rng``,
``n_params`` ...), recorded as the class and the partial's arguments.

A record is a store's word, and a store may come from someone else: it is rebuilt only into a
class of its kind (a ``Stopper`` subclass for a stopper, body stopper or a stopper among their
arguments; a class with ``ask``, ``tell``, ``state_dict`` and ``load_state_dict`` for a
learner), checked before anything is called, so a crafted record cannot make ``resume`` call
``os:system``. Its module is imported to find the class, as a config's ``plugins:`` are.

What cannot be rebuilt (a class defined in ``__main__``, a class that is not reachable by its
name, arguments that are not data) is still recorded, with the reason: resuming such a run
without the object is refused in one line that names the Python call resuming it. Resuming with
an object other than the one recorded is refused too: one store, one rule.
"""

from __future__ import annotations

import functools
import importlib
import inspect
import json
import math
import sys
from pathlib import Path
from typing import Any

from gesp_evo.errors import ConfigError
from gesp_evo.stopping import Stopper

#: the keys of ``run_experiment`` whose objects are recorded, in the order they are checked
GIVEN = ("stopper", "body_stopper", "learner")

_OBJECT = "object"


class _NotData(Exception):
    """An argument that is not JSON data (the message says which)."""


def describe(obj: Any) -> dict[str, Any]:
    """The record of ``obj``: ``{"object": "module:Qualname", "args": [...], "kwargs": {...},
    "sys_path": DIR}`` (and ``"factory": true`` for a class or a partial of one), plus
    ``"refused": why`` when it cannot be rebuilt from the record."""
    factory = inspect.isclass(obj) or isinstance(obj, functools.partial)
    cls = (obj.func if isinstance(obj, functools.partial) else obj) if factory else type(obj)
    record: dict[str, Any] = {_OBJECT: f"{cls.__module__}:{cls.__qualname__}"}
    if factory:
        record["factory"] = True
    root = _import_root(cls.__module__)
    if root is not None:
        record["sys_path"] = root
    try:
        args, kwargs = _factory_args(obj) if factory else _constructor_args(obj)
        record["args"] = [_data(a, f"argument {i}") for i, a in enumerate(args)]
        record["kwargs"] = {k: _data(v, f"argument {k!r}") for k, v in kwargs.items()}
    except _NotData as exc:
        record["refused"] = str(exc)
        return record
    if cls.__module__ == "__main__":
        record["refused"] = f"{cls.__qualname__} is defined in __main__"
    elif "<locals>" in cls.__qualname__:
        record["refused"] = f"{cls.__qualname__} is defined inside a function"
    return record


def _factory_args(obj: Any) -> tuple[tuple[Any, ...], dict[str, Any]]:
    if isinstance(obj, functools.partial):
        if not inspect.isclass(obj.func):
            raise _NotData(f"the partial wraps {obj.func!r}, not a class")
        return tuple(obj.args), dict(obj.keywords)
    return (), {}


def _constructor_args(obj: Any) -> tuple[tuple[Any, ...], dict[str, Any]]:
    get = getattr(obj, "constructor_args", None)
    if get is None:
        raise _NotData(f"{type(obj).__qualname__} does not record its constructor arguments "
                       "(derive it from gesp_evo.stopping.Stopper)")
    args, kwargs = get()
    return tuple(args), dict(kwargs)


def _data(value: Any, what: str) -> Any:
    """``value`` as JSON data (a nested recordable object as its record; a tuple as a list, a
    numpy scalar as its Python value)."""
    if hasattr(value, "item") and type(value).__module__ == "numpy" and not hasattr(value, "__len__"):
        value = value.item()
    if value is None or isinstance(value, (bool, int, str)):
        return value
    if isinstance(value, float):
        if not math.isfinite(value):
            raise _NotData(f"{what} is {value}, not JSON data")
        return value
    if isinstance(value, (list, tuple)):
        return [_data(v, what) for v in value]
    if isinstance(value, dict) and all(isinstance(k, str) for k in value):
        if _OBJECT in value:
            raise _NotData(f"{what} is a mapping with the reserved key {_OBJECT!r}")
        return {k: _data(v, what) for k, v in value.items()}
    if hasattr(value, "constructor_args"):
        inner = describe(value)
        if "refused" in inner:
            raise _NotData(f"{what}: {inner['refused']}")
        return inner
    raise _NotData(f"{what} is a {type(value).__name__}, not JSON data")


def _import_root(module: str) -> str | None:
    """The directory ``module`` was imported from (what ``sys.path`` needs to import it again)."""
    mod = sys.modules.get(module)
    file = getattr(mod, "__file__", None)
    if file is None or module == "__main__":
        return None
    path = Path(file).resolve()
    depth = len(module.split(".")) + (path.stem == "__init__")
    return str(path.parents[depth - 1])


def rebuild(record: dict[str, Any], key: str, out: str | Path) -> Any:
    """The object a record describes, built anew.

    Raises:
        ConfigError: it cannot be rebuilt (one line, naming the Python call that resumes the
            run with the object given again).
    """
    if "refused" in record:
        raise ConfigError(refusal(record, key, out, record["refused"]))
    try:
        return _build(record, "learner" if key == "learner" else "stopper")
    except (ImportError, AttributeError, TypeError, ValueError) as exc:
        why = " ".join(str(exc).split()) or type(exc).__name__
        raise ConfigError(refusal(record, key, out, why)) from None


#: what each kind of recorded object must be before it is called: a store names the class, and
#: a store someone sent must not make ``resume`` call anything else (``os:system`` ...)
_LEARNER_METHODS = ("ask", "tell", "state_dict", "load_state_dict")


def _check_kind(cls: Any, kind: str, name: str) -> None:
    """Refuse (``TypeError``) a recorded object that is not a class of its kind."""
    if kind == "stopper":
        if not (inspect.isclass(cls) and issubclass(cls, Stopper)):
            raise TypeError(f"{name} is not a gesp_evo.stopping.Stopper class")
    elif not (inspect.isclass(cls) and all(callable(getattr(cls, m, None))
                                           for m in _LEARNER_METHODS)):
        raise TypeError(f"{name} is not a learner class (ask, tell, state_dict, "
                        "load_state_dict)")


def _build(record: dict[str, Any], kind: str) -> Any:
    module, _, qualname = str(record[_OBJECT]).partition(":")
    try:
        mod = importlib.import_module(module)
    except ModuleNotFoundError as exc:
        root = record.get("sys_path")
        if exc.name != module.split(".")[0] or not root or not Path(root).is_dir():
            raise
        sys.path.insert(0, root)  # the directory the run imported it from
        mod = importlib.import_module(module)
    cls: Any = mod
    for part in qualname.split("."):
        cls = getattr(cls, part)
    _check_kind(cls, kind, str(record[_OBJECT]))
    args = [_value(a) for a in record.get("args", [])]
    kwargs = {k: _value(v) for k, v in record.get("kwargs", {}).items()}
    if record.get("factory"):
        return functools.partial(cls, *args, **kwargs) if args or kwargs else cls
    return cls(*args, **kwargs)


def _value(data: Any) -> Any:
    if isinstance(data, list):
        return [_value(v) for v in data]
    if isinstance(data, dict):
        return (_build(data, "stopper") if _OBJECT in data  # an argument recorded as an object
                else {k: _value(v) for k, v in data.items()})
    return data


def refusal(record: dict[str, Any], key: str, out: str | Path, why: str) -> str:
    """The one-line refusal to resume ``out`` without the ``key`` object it was given."""
    name = str(record[_OBJECT]).rpartition(":")[2]
    if record.get("factory"):
        return (f"{out}: the run was given {key}={name} from Python, which cannot be rebuilt "
                f"({why}); resume it from Python with the same one: "
                f"run_experiment(..., resume=True, {key}={name})")
    return (f"{out}: the run was given {key}={name}(...) from Python, which cannot be rebuilt "
            f"({why}); resume it from Python with the same object: "
            f"run_experiment(..., resume=True, {key}={name}(...))")


def same(record: dict[str, Any], obj: Any) -> bool:
    """Whether ``obj`` is what ``record`` describes (its class and arguments)."""
    return _canonical(describe(obj)) == _canonical(record)


def _canonical(record: dict[str, Any]) -> str:
    return json.dumps({k: record.get(k) for k in (_OBJECT, "args", "kwargs", "factory")},
                      sort_keys=True, default=repr)


def resolve(recorded: dict[str, Any], passed: dict[str, Any], out: str | Path
            ) -> dict[str, Any]:
    """The objects a resumed run continues under, by key: each one the run was given, rebuilt
    from its record or checked against the one passed again.

    Raises:
        ConfigError: an object that cannot be rebuilt and was not passed again, one that differs
            from the record, or one passed to a run that was not given one.
    """
    out_objects: dict[str, Any] = {}
    for key in GIVEN:
        record, obj = recorded.get(key), passed.get(key)
        if record is None and obj is not None:
            raise ConfigError(f"{out}: the run ran under its config's {key}; resuming it with "
                              f"{key}={_shown(describe(obj))} would put two rules in one store")
        if record is None:
            continue
        if obj is None:
            obj = rebuild(record, key, out)
        elif not same(record, obj):
            raise ConfigError(f"{out}: the run was given {key}={_shown(record)}; resuming it with "
                              f"{_shown(describe(obj))} would put two rules in one store")
        out_objects[key] = obj
    return out_objects


def _shown(record: dict[str, Any]) -> str:
    """``Name(arg, key=value)`` of a record, for messages."""
    name = str(record[_OBJECT]).rpartition(":")[2]
    parts = [json.dumps(a) for a in record.get("args", [])]
    parts += [f"{k}={json.dumps(v)}" for k, v in record.get("kwargs", {}).items()]
    return f"{name}({', '.join(parts)})"

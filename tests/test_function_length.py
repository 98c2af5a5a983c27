"""A function of the platform fits on a screen: none in ``gesp_evo/`` is longer than 80 lines (a
long one is a missing part: a level, a phase or a helper wants its own name), save the per-step
hot loop that a split would slow (``HOT_LOOPS``)."""

from __future__ import annotations

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "gesp_evo"
LIMIT = 80
#: functions that may be longer, and why
HOT_LOOPS = {
    # every evaluation's per-step loop: one function, so a step pays no extra call
    "evaluation.py:rollout",
}


def long_functions(root: Path, limit: int = LIMIT) -> list[str]:
    """``module:qualified.name (N lines)`` for every function or method over ``limit`` lines,
    decorators and docstring included."""
    found = []
    for path in sorted(root.rglob("*.py")):
        tree = ast.parse(path.read_text(), filename=str(path))
        stack: list[tuple[ast.AST, str]] = [(tree, "")]
        while stack:
            node, prefix = stack.pop()
            for child in ast.iter_child_nodes(node):
                if isinstance(child, ast.FunctionDef | ast.AsyncFunctionDef | ast.ClassDef):
                    name = f"{prefix}{child.name}"
                    if not isinstance(child, ast.ClassDef):
                        first = min([child.lineno] + [d.lineno for d in child.decorator_list])
                        n = (child.end_lineno or child.lineno) - first + 1
                        if n > limit:
                            found.append(f"{path.relative_to(root).as_posix()}:{name} ({n} lines)")
                    stack.append((child, name + "."))
    return sorted(found)


def test_no_function_in_the_package_is_longer_than_80_lines():
    found = long_functions(PACKAGE)
    assert [f for f in found if f.split(" (")[0] not in HOT_LOOPS] == []
    # an exception that is no longer needed goes from the list
    assert sorted({f.split(" (")[0] for f in found}) == sorted(HOT_LOOPS)


def test_the_rule_reports_a_long_function_by_name(tmp_path):
    body = "\n".join(f"    x{i} = {i}" for i in range(LIMIT))
    (tmp_path / "m.py").write_text(f"class K:\n    def short(self):\n        pass\n\n"
                                   f"    def long(self):\n    {body.replace(chr(10), chr(10) + '    ')}\n")
    assert long_functions(tmp_path) == ["m.py:K.long (81 lines)"]

"""The trial layer stays readable: no function in sim/ longer than a screen without a stated reason."""

from __future__ import annotations

import ast
from pathlib import Path

SIM = Path(__file__).resolve().parent.parent / "sim"
MAX_LINES = 80
"""A function longer than this (decorators and docstring included) must be split or listed below."""

LONG_FUNCTIONS: dict[str, str] = {}
"""``module:function`` -> why it is long. Empty: every function in sim/ fits."""


def function_lengths(source: str) -> dict[str, int]:
    """Qualified name (``Class.method``, ``outer.inner``) -> lines, of every function in ``source``."""
    lengths: dict[str, int] = {}

    def visit(node: ast.AST, prefix: str) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.FunctionDef | ast.AsyncFunctionDef | ast.ClassDef):
                name = f"{prefix}{child.name}"
                if not isinstance(child, ast.ClassDef):
                    start = min([child.lineno, *(d.lineno for d in child.decorator_list)])
                    lengths[name] = child.end_lineno - start + 1
                visit(child, f"{name}.")

    visit(ast.parse(source), "")
    return lengths


def test_no_function_in_sim_is_longer_than_a_screen_without_a_reason():
    too_long = {
        f"{path.stem}:{name}": n
        for path in sorted(SIM.glob("*.py"))
        for name, n in function_lengths(path.read_text(encoding="utf-8")).items()
        if n > MAX_LINES
    }
    unexplained = {k: n for k, n in too_long.items() if k not in LONG_FUNCTIONS}
    assert not unexplained, f"functions over {MAX_LINES} lines (split them, or say why here): {unexplained}"
    stale = sorted(set(LONG_FUNCTIONS) - set(too_long))
    assert not stale, f"listed as long but no longer over {MAX_LINES} lines: {stale}"


def test_the_length_check_sees_nested_functions_and_methods():
    body = "\n".join(f"        x{i} = {i}" for i in range(MAX_LINES + 5))
    method = "class A:\n    def short(self):\n        pass\n\n"
    lengths = function_lengths(f"{method}def outer():\n    def inner():\n{body}\n    return 1\n")
    assert lengths["A.short"] == 2
    assert lengths["outer.inner"] > MAX_LINES and lengths["outer"] > lengths["outer.inner"]

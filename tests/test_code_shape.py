"""Every function in pinclear/ reads as one idea: none is longer than 100 lines."""

from __future__ import annotations

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "pinclear"
LIMIT = 100


def test_no_function_is_longer_than_the_limit():
    long = []
    for path in sorted(PACKAGE.rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                lines = node.end_lineno - node.lineno + 1
                if lines > LIMIT:
                    long.append(
                        f"{path.relative_to(PACKAGE.parent)}:{node.lineno} {node.name} ({lines} lines)"
                    )
    assert not long, f"functions over {LIMIT} lines (split them): {long}"


def test_every_module_opens_with_a_one_line_summary():
    bad = []
    for path in sorted(PACKAGE.rglob("*.py")):
        doc = ast.get_docstring(ast.parse(path.read_text()), clean=False)
        lines = (doc or "").strip().splitlines()
        if not lines or (len(lines) > 1 and lines[1].strip()):
            bad.append(str(path.relative_to(PACKAGE.parent)))
    assert not bad, f"modules without a one-line summary docstring: {bad}"

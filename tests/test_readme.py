"""The README's Python example runs as written, and its CLI examples parse."""

from __future__ import annotations

import re
import shlex
from pathlib import Path

import pytest

from pinclear.cli import build_parser
from pinclear.cli.common import attach_negative_values

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()


def _blocks(lang: str) -> list[str]:
    return re.findall(rf"```{lang}\n(.*?)```", README, flags=re.S)


def test_readme_opens_with_the_two_commands():
    first, second = _blocks("bash")[:2]
    assert first.strip() == "pip install . && pinclear pf urdf/paper_3r.urdf --frame ee --q 0.3,-1.0,-1.2"
    assert second.strip() == 'pip install ".[test]" && python -m pytest'
    assert README.index(first) < README.index("**pinclear**")


def test_python_example_runs(monkeypatch, capsys):
    monkeypatch.chdir(ROOT)
    code = _blocks("python")[0]
    exec(compile(code, "README.md", "exec"), {})
    out = capsys.readouterr().out
    for method in ("mc", "exact", "is", "form", "sorm"):
        assert f"\n{method} " in "\n" + out


def test_cli_examples_parse():
    parser = build_parser()
    block = next(b for b in _blocks("bash") if "pinclear gri" in b)
    lines = [ln.split("#")[0].strip() for ln in block.splitlines()]
    commands = [shlex.split(ln)[1:] for ln in lines if ln.startswith("pinclear ")]
    assert len(commands) >= 8
    for argv in commands:
        # as main() reads them: a negative value right after an option is that option's value
        args = parser.parse_args(attach_negative_values(parser, argv))
        assert callable(args.run), argv


@pytest.mark.parametrize("doc", sorted(re.findall(r"\]\((docs/[^)#]+)\)", README)))
def test_linked_docs_exist(doc):
    assert (ROOT / doc).is_file(), doc

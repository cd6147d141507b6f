"""Library messages speak of the Python API's parameters (``force=True``, ``out="d"``,
``yes=True``, ``on_unreachable='skip'``), never of command-line flags; the command line
prints the same errors with its flags (:data:`pinclear.cli.LIBRARY_TO_CLI`).

The flags are the parser's own option strings (``pinclear.cli.build_parser()``), not a
list kept here."""

from __future__ import annotations

import argparse
import ast
import re
from pathlib import Path

import numpy as np
import pytest

import pinclear
from pinclear._io import check_output_file
from pinclear.cli import LIBRARY_TO_CLI, build_parser, cli_message, main
from pinclear.errors import BadConfigurationError, BadRegionError, InvalidParameterError, OutputError
from pinclear.execution import estimates
from pinclear.execution.staged import output_target

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "pinclear"

#: A flag-like word: ``--`` and a lower-case name, not inside a longer word ("r--o").
FLAG_WORD = re.compile(r"(?<![\w-])--[a-z][a-z0-9-]*(?![\w-])")

#: (file, flag) -> why a library string may hold that flag. Keep it tiny.
ALLOWED = {
    ("pinclear/viz/server.py", "--zmq-url"): "the command line of the meshcat-server process it starts",
}


def parser_flags() -> set[str]:
    """Every ``--option`` of every subcommand of the real parser."""
    parser = build_parser()
    (sub,) = (a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return {
        s for p in sub.choices.values() for a in p._actions for s in a.option_strings if s.startswith("--")
    }


def _docstrings(tree: ast.AST) -> set[int]:
    kinds = (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)
    return {
        id(node.body[0].value)
        for node in ast.walk(tree)
        if isinstance(node, kinds)
        and node.body
        and isinstance(node.body[0], ast.Expr)
        and isinstance(node.body[0].value, ast.Constant)
    }


def flags_in_source(source: str, flags: set[str]) -> list[tuple[int, str]]:
    """``(line, flag)`` of every flag of ``flags`` in a string the code builds: string
    constants and the literal parts of f-strings (docstrings, which document, aside)."""
    tree = ast.parse(source)
    docs = _docstrings(tree)
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Constant) and isinstance(node.value, str) and id(node) not in docs:
            found += [(node.lineno, m) for m in FLAG_WORD.findall(node.value) if m in flags]
    return sorted(found)


def library_files() -> list[Path]:
    """The library's modules: ``pinclear/`` without ``cli/`` and ``__main__.py``."""
    return [
        p
        for p in sorted(PACKAGE.rglob("*.py"))
        if "cli" not in p.relative_to(PACKAGE).parts[:1] and p.name != "__main__.py"
    ]


def test_no_library_string_names_a_command_line_flag():
    flags = parser_flags()
    assert {"--force", "--out", "--yes", "--samples", "--scheduler"} <= flags  # the parser was read
    found, used = [], set()
    for path in library_files():
        rel = path.relative_to(ROOT).as_posix()
        for line, flag in flags_in_source(path.read_text(encoding="utf-8"), flags):
            if (rel, flag) in ALLOWED:
                used.add((rel, flag))
            else:
                found.append(f"{rel}:{line}: {flag}")
    assert found == [], "library messages name CLI flags (name the parameter instead):\n" + "\n".join(found)
    assert used == set(ALLOWED), f"allow-list entries no longer needed: {set(ALLOWED) - used}"


def test_the_scan_reports_a_flag_in_a_raised_message_and_not_in_a_docstring():
    source = '''
def check(x, out):
    """Refused without ``--force`` (a docstring documents; it is not scanned)."""
    if x:
        raise InvalidParameterError("pass --force to overwrite it")
    print(f"written to --out {out}", "r--o", "--not-a-flag")
'''
    assert flags_in_source(source, parser_flags()) == [(5, "--force"), (6, "--out")]


def test_every_flag_the_table_prints_is_a_flag_of_the_parser():
    flags = parser_flags()
    printed = {m for _, cli in LIBRARY_TO_CLI for m in re.findall(r"--[a-z][a-z0-9-]*", cli)}
    assert printed and printed <= flags, printed - flags
    assert all("--" not in lib for lib, _ in LIBRARY_TO_CLI)


def test_the_table_translates_only_its_phrases():
    assert cli_message('out="d" exists; pass force=True') == '--out "d" exists; pass --force'
    for untouched in (
        "clearance cov=-1 must be >= 0",  # a TOML field, not the --cov flag
        'layout="x"; without="y"',  # phrases start a word
        "e_max=-1.0 must be a positive number [m]",
    ):
        assert cli_message(untouched) == untouched


def test_an_existing_output_names_force_in_the_library_and_the_flag_on_the_command_line(tmp_path, capsys):
    png = tmp_path / "figure.png"
    png.write_bytes(b"mine")
    with pytest.raises(OutputError, match=r"exists; pass force=True") as info:
        check_output_file(png, "plot")
    assert "--" not in str(info.value)

    out = tmp_path / "d"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    with pytest.raises(OutputError) as info:
        output_target(out, {"run": 1}, force=False)
    assert f'out="{out}" already holds files not made by pinclear; pass force=True' in str(info.value)
    assert "--" not in str(info.value)

    argv = ["gri", "paper_3r", "--paper-torus", "0.1,0.15", "--n", "2,2,3", "--samples", "300"]
    assert main([*argv, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert f'--out "{out}" already holds files not made by pinclear; pass --force' in err
    assert "force=True" not in err and 'out="' not in err


def test_a_long_run_asks_for_yes_true_in_the_library_and_yes_on_the_command_line(monkeypatch, capsys):
    monkeypatch.setattr(estimates, "PILOT_FROM", 1)  # this small request timed
    monkeypatch.setattr(estimates, "time_pilot", lambda pilot, p, s: p * 1.0 * s)  # 1 s a pose-sample
    with pytest.raises(InvalidParameterError) as info:
        estimates.check_duration(lambda p, s: None, poses=24, samples=400, yes=False, command="gri")
    message = str(info.value)
    assert "with n_samples=400 over 24 poses" in message and "pass yes=True to run it anyway" in message
    assert "--" not in message

    argv = ["gri", "paper_3r", "--paper-torus", "0.1,0.15", "--n", "2,3,4", "--samples", "400"]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "with --samples 400 over 24 poses" in err and "pass --yes to run it anyway" in err, err
    assert "yes=True" not in err


def test_a_closed_chain_pose_names_q_in_the_library_and_the_flag_on_the_command_line(capsys):
    mech = pinclear.load_mechanism("paper_5r")
    with pytest.raises(BadConfigurationError) as info:
        mech.pose([1.0, 2.0, 3.0])
    assert str(info.value).startswith('q for closed chain "paper_5r" takes the 2 active joint values')

    assert main(["pf", "paper_5r", "--q", "1,2,3"]) == 2
    assert 'error: --q for closed chain "paper_5r" takes the 2 active' in capsys.readouterr().err


def test_an_unreachable_region_names_on_unreachable_in_the_library_and_the_flag_on_the_command_line(capsys):
    from pinclear.workspace import PointSet, workspace_gri

    mech = pinclear.load_mechanism("paper_3r")
    far = PointSet(np.array([[5.0, 5.0, 5.0], [5.0, 5.5, 5.0]]))
    with pytest.raises(BadRegionError) as info:
        workspace_gri(mech, far, n_samples=100)
    assert "pass on_unreachable='skip' to average over the reachable points" in str(info.value)
    assert "--" not in str(info.value)

    assert main(["gri", "paper_3r", "--box", "5,5,5,6,6,6", "--n", "2,2,2", "--samples", "100"]) == 2
    assert "pass --skip-unreachable to average over the reachable points" in capsys.readouterr().err


def test_a_bad_scheduler_names_scheduler_in_the_library_and_the_flag_on_the_command_line(capsys):
    pytest.importorskip("distributed")
    from pinclear.execution import dask_client
    from pinclear.execution.executors import ExecutionError

    with pytest.raises(ExecutionError, match=r"^scheduler='foo' must be an address like tcp://"):
        with dask_client(scheduler="foo"):
            pass

    argv = ["gri", "paper_3r", "--paper-torus", "0.1,0.15", "--n", "2,2,3", "--samples", "300"]
    assert main([*argv, "--scheduler", "foo"]) == 2
    assert "error: --scheduler 'foo' must be an address like tcp://" in capsys.readouterr().err

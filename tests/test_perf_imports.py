"""Fixed costs: ``import pinclear`` and ``pinclear pf`` load nothing heavy they do not use.

No timings here (benchmarks/bench_arms.py times them): the checks are on which modules
a fresh interpreter has loaded, which is what the import time is made of.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pinclear

ROOT = Path(__file__).resolve().parents[1]
HEAVY = ("scipy", "yourdfpy", "trimesh", "matplotlib", "meshcat", "openturns", "lxml", "example_robot_data")


def _modules_after(code: str) -> set[str]:
    script = code + "\nimport json, sys\nprint(json.dumps(sorted(sys.modules)))"
    env = dict(os.environ, PYTHONPATH=str(ROOT), OPENBLAS_NUM_THREADS="1")
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, env=env, check=True)
    return set(json.loads(out.stdout.strip().splitlines()[-1]))


def _loaded_after(code: str) -> set[str]:
    return {m.split(".")[0] for m in _modules_after(code)}


PF_3R = (
    "import contextlib, io\nfrom pinclear.cli import main\n"
    "with contextlib.redirect_stdout(io.StringIO()):\n"
    "    assert main(['pf', 'urdf/paper_3r.urdf', '--frame', 'ee', '--q', '0.3,-1.0,-1.2']) == 0"
)
#: What ``pf`` on a serial arm has no use for: the other commands, the workspace layer,
#: the paper's wing, a metadata lookup for the version, the second-order model (the
#: linearisation check uses the linear control), the many-pose kernels, and what the
#: standard library and numpy would load for a TOML document, a masked array
#: (``np.quantile``), ``statistics`` (the normal quantile is its C function), an XML tree
#: or argparse's terminal size (``shutil``).
NOT_FOR_PF = (
    "pinclear.workspace",
    "pinclear.paper",
    "pinclear.cli.gri",
    "importlib.metadata",
    "pinclear.limit_state.quadratic",
    "pinclear.mechanisms.second_order",
    "pinclear.reliability.batch",
    "pinclear.reliability.control_variate",
    "numpy.ma",
    "statistics",
    "shutil",
    "xml.etree",
    "tomllib",
    "difflib",
)


def test_import_pinclear_loads_nothing_heavy():
    loaded = _loaded_after("import pinclear")
    assert not loaded & set(HEAVY), loaded & set(HEAVY)
    assert "pinocchio" not in loaded  # even Pinocchio waits for the first use


def test_pf_on_the_3r_loads_neither_scipy_nor_urdf_tools():
    loaded = _loaded_after(
        "import contextlib, io\nfrom pinclear.cli import main\n"
        "with contextlib.redirect_stdout(io.StringIO()):\n"
        "    assert main(['pf', 'paper_3r', '--q=0.3,-1,-1.2', '--samples', '2000']) == 0"
    )
    assert not loaded & set(HEAVY), loaded & set(HEAVY)


def _under(modules: set[str], prefix: str) -> set[str]:
    return {m for m in modules if m == prefix or m.startswith(prefix + ".")}


def test_pf_on_a_serial_arm_imports_only_what_it_runs():
    loaded = _modules_after(f"import os\nos.chdir({str(ROOT)!r})\n" + PF_3R)
    assert "pinclear.cli.pf" in loaded
    found = {name: _under(loaded, name) for name in NOT_FOR_PF}
    assert not any(found.values()), found


def test_pf_on_a_serial_arm_imports_no_closed_chain_module():
    loaded = _modules_after(f"import os\nos.chdir({str(ROOT)!r})\n" + PF_3R)
    assert not _under(loaded, "pinclear.mechanisms.closed")


def test_import_check_sees_a_module_that_was_imported():
    """Negative control: the same check, after a run that does load the workspace layer."""
    loaded = _modules_after(f"import os\nos.chdir({str(ROOT)!r})\n" + PF_3R + "\nimport pinclear.workspace")
    assert _under(loaded, "pinclear.workspace")


def test_lazy_exports_cover_all_and_resolve():
    assert set(pinclear._EXPORTS) | {"__version__"} == set(pinclear.__all__)
    assert set(pinclear.__all__) <= set(dir(pinclear))
    assert pinclear.load_robot.__module__.startswith("pinclear.mechanisms")
    try:
        pinclear.no_such_name  # noqa: B018
    except AttributeError as exc:
        assert "no_such_name" in str(exc)
    else:  # pragma: no cover
        raise AssertionError("unknown attribute did not raise")


def test_static_imports_and_all_are_the_exports_list():
    """``__all__`` and the ``TYPE_CHECKING`` imports (what mypy and the API reference
    read) name exactly ``_EXPORTS``, each from the module ``_EXPORTS`` says."""
    import ast

    tree = ast.parse((ROOT / "pinclear" / "__init__.py").read_text(encoding="utf-8"))
    static: dict[str, str] = {}
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and getattr(node.test, "id", None) == "TYPE_CHECKING":
            for imp in node.body:
                assert isinstance(imp, ast.ImportFrom)
                static.update({a.name: "." * imp.level + (imp.module or "") for a in imp.names})
    assert static == pinclear._EXPORTS


def test_pf_with_json_output_and_a_clearance_file_loads_what_those_need():
    """The deferred imports still arrive when a run needs them (and the run succeeds)."""
    # (the probe script itself imports json, so only the clearance reader is looked for)
    loaded = _modules_after(
        f"import os\nos.chdir({str(ROOT)!r})\n"
        "import contextlib, io\nfrom pinclear.cli import main\n"
        "with contextlib.redirect_stdout(io.StringIO()):\n"
        "    assert main(['pf', 'urdf/paper_3r.urdf', '--frame', 'ee', '--q', '0.3,-1.0,-1.2', "
        "'--samples', '2000', '--json', '--clearances', 'examples/clearances.toml']) == 0"
    )
    assert "pinclear.clearance.toml" in loaded

"""The documentation site builds with ``mkdocs build --strict`` and documents every public name.

The build is the one a user runs (``mkdocs.yml`` at the top level, mkdocstrings reading the
docstrings of this tree); a broken link, a missing snippet, a page left out of the nav or a
docstring griffe cannot parse fails it. The drift check then reads the site's Sphinx
inventory (``objects.inv``, written by mkdocstrings) and requires an API entry for every name
in ``pinclear.__all__``, every public module and every name in each public module's
``__all__`` (or, without one, each public function, class and constant it defines): the list
of names comes from the source files, not from the site.
"""

from __future__ import annotations

import ast
import importlib.util
import os
import subprocess
import sys
import zlib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "pinclear"

_NEEDED = ("mkdocs", "material", "mkdocstrings", "mkdocstrings_handlers.python")


def _missing_docs_packages() -> list[str]:
    missing = []
    for name in _NEEDED:
        try:
            found = importlib.util.find_spec(name) is not None
        except ModuleNotFoundError:
            found = False
        if not found:
            missing.append(name)
    return missing


@pytest.fixture(scope="module")
def site(tmp_path_factory) -> tuple[subprocess.CompletedProcess, Path]:
    missing = _missing_docs_packages()
    if missing:
        pytest.skip(f'the docs site needs {", ".join(missing)}: pip install ".[docs]"')
    out = tmp_path_factory.mktemp("site")
    env = dict(os.environ, NO_MKDOCS_2_WARNING="1", PYTHONPATH=str(ROOT))
    res = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "--quiet", "-f", "mkdocs.yml", "-d", str(out)],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    return res, out


def _inventory(site_dir: Path) -> set[str]:
    raw = (site_dir / "objects.inv").read_bytes()
    header = raw.split(b"\n", 4)
    assert header[0] == b"# Sphinx inventory version 2", header[0]
    body = zlib.decompress(header[4]).decode()
    return {line.split(" ", 1)[0] for line in body.splitlines() if line.strip()}


def _public_modules() -> dict[str, Path]:
    """Dotted name -> file of every module of pinclear with no ``_``-prefixed part."""
    modules = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        parts = list(path.relative_to(ROOT).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        if any(p.startswith("_") for p in parts):
            continue
        modules[".".join(parts)] = path
    return modules


def _public_names(path: Path) -> list[str]:
    """``__all__`` of a module, or the public functions, classes and constants it defines."""
    tree = ast.parse(path.read_text(), filename=str(path))
    defined = []
    for node in tree.body:
        targets = []
        if isinstance(node, ast.Assign):
            targets = [t.id for t in node.targets if isinstance(t, ast.Name)]
        elif isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
            targets = [node.target.id]
        elif isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef | ast.ClassDef):
            targets = [node.name]
        if "__all__" in targets:
            return list(ast.literal_eval(node.value))
        defined += [t for t in targets if not t.startswith("_")]
    return defined


def test_mkdocs_build_strict_passes(site):
    res, out = site
    assert res.returncode == 0, f"mkdocs build --strict failed:\n{res.stdout}\n{res.stderr}"
    for page in ("index.html", "api/index.html", "examples/serial_arm/index.html"):
        assert (out / page).is_file(), page


def test_every_public_name_has_an_api_entry(site):
    res, out = site
    if res.returncode != 0:
        pytest.fail("the site did not build (see test_mkdocs_build_strict_passes)")
    inventory = _inventory(out)
    modules = _public_modules()
    expected = [f"pinclear.{n}" for n in _public_names(PACKAGE / "__init__.py") if not n.startswith("__")]
    for module, path in modules.items():
        expected.append(module)
        if module != "pinclear":
            expected += [f"{module}.{n}" for n in _public_names(path)]
    missing = sorted(set(expected) - inventory)
    assert not missing, (
        f"{len(missing)} public names have no entry in the API reference: {missing}. A new module "
        "inside a documented subpackage is picked up by itself (give its names docstrings and an "
        "__all__); a new top-level module or subpackage pinclear.X needs docs/api/X.md containing "
        "'::: pinclear.X' and a line under 'API reference' in mkdocs.yml's nav."
    )


def test_private_names_stay_out_of_the_reference(site):
    """Only the public API is documented: ``_``-prefixed modules and helpers have no entry."""
    res, out = site
    if res.returncode != 0:
        pytest.fail("the site did not build (see test_mkdocs_build_strict_passes)")
    inventory = _inventory(out)
    assert "pinclear.failure_probability" in inventory
    assert "pinclear.mechanisms.closed.chain.ClosedChain" in inventory
    assert not {"pinclear._io", "pinclear._validate", "pinclear._validate.resolve_seed"} & inventory
    assert "pinclear.reliability.form.search._symmetry_starts" not in inventory

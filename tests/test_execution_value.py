"""One ``Execution`` value says where a run executes; its fields are not separate keywords."""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest

from pinclear.design import sweep
from pinclear.errors import InvalidParameterError
from pinclear.execution import Execution
from pinclear.iso9283 import iso9283
from pinclear.paper.family import paper_3r_family
from pinclear.workspace.indices import gri, workspace_gri


@pytest.fixture(scope="module")
def poses():
    """Limit states and weights of six poses of the 3R torus."""
    mech, region, _ = paper_3r_family(region_n=(1, 2, 3))(0.12)
    quad = region.quadrature()
    qs = mech.configurations(quad.points).configurations
    return [mech.limit_state_at(q) for q in qs], quad.weights


def test_gri_with_a_separate_executor_keyword_is_a_type_error_naming_it(poses):
    states, w = poses
    with ThreadPoolExecutor(1) as pool, pytest.raises(TypeError, match=r"gri\(\).*'executor'.*execution="):
        gri(states, w, n_samples=1000, executor=pool)


@pytest.mark.parametrize(
    ("function", "keyword"),
    [
        (lambda **kw: workspace_gri(None, None, **kw), "store"),
        (lambda **kw: workspace_gri(None, None, **kw), "chunk_size"),
        (lambda **kw: sweep("t", [0.1], None, **kw), "client"),
        (lambda **kw: sweep("t", [0.1], None, **kw), "store_spec"),
        (lambda **kw: iso9283(None, None, **kw), "client"),
        (lambda **kw: iso9283(None, None, **kw), "executor"),
    ],
)
def test_every_run_refuses_an_execution_field_passed_on_its_own(function, keyword):
    with pytest.raises(TypeError, match=f"'{keyword}'"):
        function(**{keyword: object()})


def test_gri_accepts_an_execution_and_gives_the_one_piece_numbers(poses):
    states, w = poses
    whole = gri(states, w, n_samples=2000, seed=4)
    with ThreadPoolExecutor(2) as pool:
        chunked = gri(states, w, n_samples=2000, seed=4, execution=Execution(executor=pool, chunk_size=2))
    assert chunked.details["n_chunks"] == 3
    np.testing.assert_array_equal(chunked.p_f, whole.p_f)
    assert chunked.gri == whole.gri


def test_a_store_directory_is_kept_as_a_path(tmp_path):
    assert Execution(store=str(tmp_path)).store == tmp_path
    assert Execution(store=tmp_path / "s").store == Path(tmp_path / "s")
    assert Execution().store is None


class _NotAPath:
    def __repr__(self) -> str:
        return "<not a path>"


@pytest.mark.parametrize("store", [3, b"dir", True, _NotAPath(), ""])
def test_a_store_that_is_not_a_directory_path_is_refused_naming_it(store):
    with pytest.raises(InvalidParameterError, match="store=") as info:
        Execution(store=store)
    assert repr(store) in str(info.value)
    assert "os.PathLike" in str(info.value) or "non-empty" in str(info.value)


def test_iso9283_refuses_an_execution_with_a_store(tmp_path):
    with pytest.raises(InvalidParameterError, match="iso9283 keeps no results store"):
        iso9283(None, None, execution=Execution(store=tmp_path))

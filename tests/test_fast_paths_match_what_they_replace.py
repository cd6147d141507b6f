"""The lighter replacements pf uses at start-up give what the library they replace gives.

Each replaces an import a one-pose command would otherwise pay for (``numpy.ma`` through
``np.quantile``, ``statistics``, ``xml.etree``, ``shutil``); the truth is that library.
"""

from __future__ import annotations

import shutil
import statistics
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from pinclear.cli.parsing import terminal_columns
from pinclear.errors import UrdfError
from pinclear.mechanisms.robots import _check_xml, mimic_relations
from pinclear.reliability.paired_sampling import _quantile
from pinclear.reliability.result import generalised_beta, std_normal_cdf


@pytest.mark.parametrize("n", [1, 2, 3, 10, 101, 4096, 12345])
@pytest.mark.parametrize("q", [0.0, 0.01, 0.5, 0.9, 0.99, 1.0])
def test_quantile_is_numpys_to_the_last_bit(n, q):
    rng = np.random.default_rng(n)
    for _ in range(5):
        x = rng.standard_normal(n) * rng.exponential()
        assert _quantile(x, q) == float(np.quantile(x, q))


def test_quantile_of_an_array_with_nan_is_nan_as_numpys():
    x = np.array([0.1, np.nan, 0.3])
    assert np.isnan(_quantile(x, 0.5)) and np.isnan(np.quantile(x, 0.5))


def test_normal_cdf_and_beta_are_statistics_normaldist_to_the_last_bit():
    rng = np.random.default_rng(0)
    nd = statistics.NormalDist()
    for x in [*(3.0 * rng.standard_normal(500)), 0.0, -0.0, 8.3, -8.3, 40.0, -40.0]:
        assert std_normal_cdf(float(x)) == nd.cdf(float(x))
    for p in [*rng.random(500), *(10.0 ** -rng.uniform(0, 300, 200)), 0.5, 1e-16, 1 - 1e-16]:
        assert generalised_beta(float(p)) == -nd.inv_cdf(float(p))
    assert generalised_beta(0.0) is None and generalised_beta(1.0) is None


@pytest.mark.parametrize("columns", [None, "100", "37", "abc", "0", "-5"])
def test_terminal_columns_are_shutils(monkeypatch, columns):
    if columns is None:
        monkeypatch.delenv("COLUMNS", raising=False)
    else:
        monkeypatch.setenv("COLUMNS", columns)
    assert terminal_columns() == shutil.get_terminal_size().columns


def test_help_is_wrapped_to_the_terminal_width(monkeypatch, capsys):
    from pinclear.cli import main

    def help_lines(columns: str) -> list[str]:
        monkeypatch.setenv("COLUMNS", columns)
        assert main(["pf", "--help"]) == 0
        text = capsys.readouterr().out
        return text.split("\nexample:")[0].splitlines()  # the worked examples are kept as written

    narrow, wide = help_lines("60"), help_lines("200")
    assert max(map(len, narrow)) <= 60 < max(map(len, wide))
    assert len(narrow) > len(wide)


URDFS = {
    "empty": "",
    "mismatched": "<robot><link></robot>",
    "wrong root": "<foo/>",
    "no limit": '<robot name="r"><joint name="j1" type="revolute"><parent link="a"/></joint></robot>',
    "limit below a child": (
        '<robot name="r"><joint name="j1" type="prismatic"><x><limit/></x></joint></robot>'
    ),
    "transmission joint": '<robot name="r"><transmission><joint name="j1"/></transmission></robot>',
    "continuous": '<robot name="r"><joint name="j1" type="continuous"/></robot>',
    "limit as an attribute": '<robot name="r"><joint name="j1" type="revolute" limit="1"/></robot>',
    "limited": '<robot name="r"><joint name="j1" type="revolute"><limit lower="0"/></joint></robot>',
}


def _element_tree_verdict(path) -> str:
    """What the XML check says, derived with ElementTree (the reader it replaces)."""
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as exc:
        return f"not well-formed XML: {exc}"
    if root.tag != "robot":
        return f"has root element <{root.tag}>"
    for joint in root.iter("joint"):
        if joint.get("type") in ("revolute", "prismatic") and joint.find("limit") is None:
            return f'joint "{joint.get("name")}" has no <limit>'
    return "ok"


@pytest.mark.parametrize("case", sorted(URDFS))
def test_urdf_check_says_what_element_tree_finds(tmp_path, case):
    path = tmp_path / "robot.urdf"
    path.write_text(URDFS[case])
    expected = _element_tree_verdict(path)
    if expected == "ok":
        _check_xml(path)
    else:
        with pytest.raises(UrdfError) as info:
            _check_xml(path)
        assert expected in str(info.value)


def test_mimic_relations_of_a_urdf_without_mimic_is_empty_and_with_one_is_read():
    plain = '<robot name="r"><joint name="a" type="revolute"><limit/></joint></robot>'
    assert mimic_relations(plain) == ()
    mimic = (
        '<robot name="r"><joint name="b" type="revolute">'
        '<mimic joint="a" multiplier="-1" offset="0.5"/></joint></robot>'
    )
    assert mimic_relations(mimic) == (("b", "a", -1.0, 0.5),)

"""One-dimensional quadrature rules, each with an embedded lower-order rule.

Every rule returns nodes, weights and *low* weights on the same nodes: the low rule is
the interpolatory rule on every other node (zero weight on the others). The difference
between the two integrals is a cheap, conservative estimate of the quadrature error of
the main rule, at no extra integrand evaluation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..errors import BadRegionError

__all__ = ["QUADRATURE_RULES", "Rule1D", "rule_1d"]

#: Names of the 1-D rules: Gauss-Legendre, midpoint (uniform cells), and the
#: trapezoid rule on a full period (exact for trigonometric polynomials).
QUADRATURE_RULES = ("gauss", "midpoint", "periodic")


@dataclass(frozen=True)
class Rule1D:
    """Nodes and weights of a 1-D rule on ``[a, b]``.

    Attributes:
        nodes: ``(n,)`` nodes.
        weights: ``(n,)`` weights of the main rule (sum ``b - a``).
        weights_low: ``(n,)`` weights of the embedded lower-order rule.
    """

    nodes: np.ndarray = field(repr=False)
    weights: np.ndarray = field(repr=False)
    weights_low: np.ndarray = field(repr=False)


def _interpolatory(nodes: np.ndarray, a: float, b: float) -> np.ndarray:
    """Weights integrating polynomials of degree < len(nodes) exactly on ``[a, b]``."""
    m = nodes.size
    x = (2.0 * nodes - (a + b)) / (b - a)  # to [-1, 1]
    vander = np.polynomial.legendre.legvander(x, m - 1).T  # (m, m)
    moments = np.zeros(m)
    moments[0] = 2.0  # int P_0 = 2, int P_k = 0 for k > 0
    w = np.linalg.solve(vander, moments)
    return w * (b - a) / 2.0


def rule_1d(kind: str, n: int, a: float, b: float) -> Rule1D:
    """A 1-D rule of ``n`` nodes on ``[a, b]``.

    Args:
        kind: ``"gauss"`` (Gauss-Legendre), ``"midpoint"`` (cell centres of ``n``
            equal cells) or ``"periodic"`` (``n`` equally spaced nodes on a period
            ``[a, b)``, equal weights).
        n: Number of nodes (>= 1).
        a: Lower end.
        b: Upper end (> a).

    Raises:
        BadRegionError: unknown kind, ``n < 1`` or an empty interval.
    """
    if kind not in QUADRATURE_RULES:
        raise BadRegionError(f"quadrature rule {kind!r} is not valid; valid rules: {list(QUADRATURE_RULES)}")
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise BadRegionError(f"a quadrature rule needs n >= 1 nodes; got n={n!r}")
    if not (math.isfinite(a) and math.isfinite(b) and b > a):
        raise BadRegionError(f"quadrature interval [{a!r}, {b!r}] is empty or not finite; need a < b")
    n = int(n)
    h = b - a
    if kind == "gauss":
        x, w = np.polynomial.legendre.leggauss(n)
        nodes = a + (x + 1.0) * h / 2.0
        weights = w * h / 2.0
    elif kind == "midpoint":
        nodes = a + (np.arange(n) + 0.5) * h / n
        weights = np.full(n, h / n)
    else:
        nodes = a + np.arange(n) * h / n
        weights = np.full(n, h / n)
    low = np.zeros(n)
    if n == 1:
        low[:] = weights
    elif kind == "periodic":
        low[::2] = h / len(range(0, n, 2))
    else:
        keep = np.arange(0, n, 2) if n % 2 else np.r_[np.arange(0, n - 1, 2), n - 1]
        low[keep] = _interpolatory(nodes[keep], a, b)
    return Rule1D(nodes=nodes, weights=weights, weights_low=low)

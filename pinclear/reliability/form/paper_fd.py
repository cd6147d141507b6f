"""The paper's FORM/SORM derivatives: finite differences with its ``epsilon`` and ``iota``.

The paper (Appendix A.2-A.3 and section 4.1) ran FORM and SORM with a convergence
tolerance ``epsilon = 1e-3`` on the Rackwitz search of Eq. 21 and a coordinate step
``iota = 1e-4`` for the partial derivatives (first order for the search, second order
for the curvatures of Eq. 23), and blamed its Table 2 misses on these two choices.
``variant="paper-fd"`` of :func:`~pinclear.reliability.form.form` and
:func:`~pinclear.reliability.sorm.sorm` reproduces that: the limit state is wrapped in
:class:`FiniteDifferenceLimitState` (its gradient and Hessian are forward differences
of ``g`` with step ``iota`` in the standard-normal coordinates ``u``) and fed to the
paper's single search from the origin with ``tol = epsilon``. Everything else (the
iHLRF iteration, the curvature formula, Breitung's Eq. 23) is pinclear's own, so the
difference between ``"paper-fd"`` and ``"single"`` is the derivatives and the
tolerance alone.
"""

from __future__ import annotations

import numpy as np

from ...errors import InvalidParameterError

__all__ = ["EPSILON", "IOTA", "FiniteDifferenceLimitState", "prepare"]

#: The paper's convergence tolerance of the design-point search (section 4.1).
EPSILON = 1e-3
#: The paper's coordinate step of the finite-difference derivatives (section 4.1).
IOTA = 1e-4


class FiniteDifferenceLimitState:
    """A limit state whose ``gradient`` and ``hessian`` are forward differences of ``value``.

    ``grad_i = (g(u + h e_i) - g(u)) / h`` and
    ``H_ij = (g(u + h e_i + h e_j) - g(u + h e_i) - g(u + h e_j) + g(u)) / h^2``, both with
    truncation error O(h). Each derivative is one batched ``value`` call of the wrapped
    limit state (``dim + 1`` rows for the gradient, ``1 + dim + dim (dim + 1) / 2`` for the
    Hessian); :attr:`n_values` counts these rows, which the evaluation counter of the
    method does not see.

    Args:
        limit_state: Any object with ``dim``, ``e_max`` and a batched ``value(u)``.
        step: The coordinate step ``h`` in ``u`` (the paper's ``iota``), one number or
            one per coordinate (``(dim,)``, e.g. a step fixed in physical units
            divided by each coordinate's standard deviation).

    Raises:
        InvalidParameterError: ``step`` is not positive and finite, or not one value
            or ``dim`` values.
    """

    def __init__(self, limit_state, step=IOTA):
        self.inner = limit_state
        self.dim = int(limit_state.dim)
        self.e_max = float(limit_state.e_max)
        self.step = _steps(step, self.dim)
        self.n_values = 0

    @property
    def component(self) -> str:
        """The wrapped limit state's error component (``"translation"`` if unsaid)."""
        return getattr(self.inner, "component", "translation")

    @property
    def clearance(self):
        """The wrapped limit state's clearance spec (None if it has none)."""
        return getattr(self.inner, "clearance", None)

    @property
    def angle_indices(self):
        """The wrapped limit state's clearance-angle indices (None if it has none)."""
        return getattr(self.inner, "angle_indices", None)

    def value(self, u: np.ndarray) -> np.ndarray:
        """``g`` at the rows of ``u``: the wrapped limit state's own value."""
        return self.inner.value(u)

    def _values(self, rows: np.ndarray) -> np.ndarray:
        self.n_values += rows.shape[0]
        return np.asarray(self.inner.value(rows), dtype=float).reshape(-1)

    def gradient(self, u: np.ndarray) -> np.ndarray:
        """Forward-difference gradient ``(dim,)`` at one point ``u``."""
        u = np.asarray(u, dtype=float).ravel()
        h = self.step
        g = self._values(np.vstack([u, u + np.diag(h)]))
        return (g[1:] - g[0]) / h

    def hessian(self, u: np.ndarray) -> np.ndarray:
        """Forward-difference Hessian ``(dim, dim)`` at one point ``u``."""
        u = np.asarray(u, dtype=float).ravel()
        h, n = self.step, self.dim
        i, j = np.triu_indices(n)
        eye = np.diag(h)
        g = self._values(np.vstack([u, u + eye, u + eye[i] + eye[j]]))
        g0, gi, gij = g[0], g[1 : n + 1], g[n + 1 :]
        hess = np.zeros((n, n))
        hess[i, j] = (gij - gi[i] - gi[j] + g0) / (h[i] * h[j])
        hess[j, i] = hess[i, j]
        return hess


def _steps(step, dim: int) -> np.ndarray:
    """``step`` as ``(dim,)`` positive finite steps."""
    try:
        h = np.asarray(step, dtype=float)
    except (TypeError, ValueError):
        raise InvalidParameterError(f"step={step!r} must be a positive number or {dim} of them") from None
    if h.ndim > 1 or (h.ndim == 1 and h.shape[0] != dim) or not np.all(np.isfinite(h)) or np.any(h <= 0):
        raise InvalidParameterError(
            f"step={step!r} must be a positive finite number or {dim} of them (one per coordinate)"
        )
    return np.broadcast_to(h, (dim,)).copy()


def prepare(limit_state, variant: str, tol: float, design_points) -> tuple[object, float, str]:
    """``(limit_state, tol, derivatives)`` for ``variant``: the paper's ones for ``"paper-fd"``.

    Other variants pass through unchanged with ``derivatives="exact"``.

    Raises:
        InvalidParameterError: ``variant="paper-fd"`` with ``design_points`` (the
            paper's variant runs the paper's search; reusing points would skip it).
    """
    if variant != "paper-fd":
        return limit_state, tol, "exact"
    if design_points is not None:
        raise InvalidParameterError(
            "variant='paper-fd' runs the paper's search with finite differences; it does not "
            "take design_points (use variant='single' to reuse points)"
        )
    return (
        FiniteDifferenceLimitState(limit_state),
        EPSILON,
        f"finite differences (iota={IOTA:g}, epsilon={EPSILON:g})",
    )


def fd_values(limit_state) -> int:
    """Value rows spent on finite differences (0 for a limit state with exact derivatives)."""
    return (
        int(getattr(limit_state, "n_values", 0)) if isinstance(limit_state, FiniteDifferenceLimitState) else 0
    )

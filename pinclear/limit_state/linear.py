"""The kinematic limit state in standard-normal space, ``g(u) = e_max - e_T(u)``.

Reliability methods see only this module's objects: they know nothing about robots.
``u`` is the vector of all standard normals (CONVENTIONS section 3): five per
clearance joint in the order ``(Bz, Bxy, g, bxy, bz)``, base to tip and chain by chain,
then one per actuator error. The end-effector error is linear in the screws::

    dp(u) = M de(u) + A dq(u),    e_T(u) = || rows of dp ||

with ``M`` from :func:`pinclear.mechanisms.serial.propagation.error_map` (or a loop-closure map
for parallel mechanisms). Values, exact gradients and exact Hessians follow from the chain
rule through the screw model (no finite-difference steps), and given the clearance
angles the error is Gaussian (:meth:`ClearanceLimitState.conditional_gaussian`).

When Eq. 3 is read with one ``xi`` per joint (``ClearanceSpec`` ``xi="per_joint"``),
``u`` holds one normal per such joint; every formula is evaluated on the
five-per-joint layout ``E u`` (:meth:`pinclear.clearance.ResolvedClearances.expand`)
and derivatives are pulled back, ``grad = E^T grad_5``, ``Hess = E^T Hess_5 E``. The
conditional-Gaussian structure is then gone (the angle's normal also moves the
magnitudes), and ``conditional_gaussian`` / ``angle_periods`` are absent, so
``method="exact"`` refuses such a limit state; MC, IS, FORM and SORM apply.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property
from typing import Literal, cast

import numpy as np

from ..clearance import ClearanceSpec, ResolvedClearances
from ..errors import InvalidParameterError, ReliabilityError

__all__ = [
    "COMPONENTS",
    "ClearanceLimitState",
    "LinearErrorModel",
    "NoConditionalStructureError",
    "check_component",
    "check_e_max",
    "squared_threshold",
]

#: Which rows of ``dp = [dp_r; dp_t]`` the performance function measures.
COMPONENTS: dict[str, slice] = {"translation": slice(3, 6), "rotation": slice(0, 3)}
#: A name of :data:`COMPONENTS`.
Component = Literal["translation", "rotation"]


def check_e_max(e_max: float) -> float:
    """Validate the error threshold ``e_max`` (> 0, finite)."""
    try:
        value = float(e_max)
    except (TypeError, ValueError):
        raise InvalidParameterError(f"e_max={e_max!r} must be a positive number [m or rad]") from None
    if not (math.isfinite(value) and value > 0.0):
        raise InvalidParameterError(f"e_max={e_max!r} must be a positive finite number [m or rad]")
    return value


def squared_threshold(e_max: float) -> float:
    """``e_max**2`` for comparing squared errors, ``inf`` where the square would overflow
    (an error never comes near 1e150 m, so the comparison is the same)."""
    return e_max * e_max if e_max < 1e150 else math.inf


def check_component(component: str) -> Component:
    """Validate the measured error component (``"translation"`` or ``"rotation"``)."""
    if component not in COMPONENTS:
        raise InvalidParameterError(f"component={component!r} is not valid; valid: {sorted(COMPONENTS)}")
    return cast(Component, component)


@dataclass(frozen=True)
class LinearErrorModel:
    """End-effector error as a linear function of the clearance screws.

    Attributes:
        matrix: ``(6, 6n)`` map from stacked screws ``[dr; dt]`` to ``[dp_r; dp_t]``.
        clearances: Means and covs of the clearance parameters, and actuators.
        actuator_matrix: ``(6, n_a)`` map from actuator errors to ``dp``.
        note: Free text on how the map was built (pose, rule), for reports.
    """

    matrix: np.ndarray = field(repr=False)
    clearances: ResolvedClearances
    actuator_matrix: np.ndarray = field(default=None, repr=False)  # type: ignore[arg-type]
    note: str = ""

    def __post_init__(self) -> None:
        m = np.asarray(self.matrix, dtype=float)
        n = self.clearances.n_joints
        if m.shape != (6, 6 * n):
            raise InvalidParameterError(
                f"error map has shape {m.shape}; expected (6, {6 * n}) for {n} clearance joints"
            )
        na = len(self.clearances.actuated_names)
        a = np.zeros((6, na)) if self.actuator_matrix is None else np.asarray(self.actuator_matrix, float)
        if a.shape != (6, na):
            raise InvalidParameterError(
                f"actuator map has shape {a.shape}; expected (6, {na}) for {na} actuators"
            )
        object.__setattr__(self, "matrix", m)
        object.__setattr__(self, "actuator_matrix", a)

    @property
    def dim(self) -> int:
        """Dimension of standard-normal space."""
        return self.clearances.dim

    def errors(self, u: np.ndarray) -> np.ndarray:
        """End-effector errors ``(N, 6)`` for standard normals ``(N, dim)``."""
        u = np.atleast_2d(np.asarray(u, dtype=float))
        screws = self.clearances.screws(u).reshape(u.shape[0], -1)
        out = screws @ self.matrix.T
        if self.actuator_matrix.shape[1]:
            out += self.clearances.actuator_errors(u) @ self.actuator_matrix.T
        return out


class NoConditionalStructureError(ReliabilityError, AttributeError):
    """The conditional-Gaussian structure is absent (shared ``xi`` per joint).

    An :class:`AttributeError` too, so that the structural protocol checks
    (``hasattr``, :func:`pinclear.reliability.protocols.require`) see the attribute as
    missing and say which methods apply instead.
    """


@dataclass(frozen=True)
class ClearanceLimitState:
    """``g(u) = e_max - e_T(u)`` with exact derivatives.

    Attributes:
        error_model: The linear error model at one pose.
        e_max: Admissible error in [m] (translation) or [rad] (rotation).
        component: ``"translation"`` (``e_T = ||dp_t||``) or ``"rotation"``.
    """

    error_model: LinearErrorModel
    e_max: float = 1e-3
    component: Component = "translation"

    def __post_init__(self) -> None:
        object.__setattr__(self, "e_max", check_e_max(self.e_max))
        check_component(self.component)

    # -- structure -------------------------------------------------------------
    @property
    def dim(self) -> int:
        """Dimension of ``u``."""
        return self.error_model.dim

    @property
    def clearances(self) -> ResolvedClearances:
        """The resolved clearance parameters."""
        return self.error_model.clearances

    @property
    def clearance(self) -> ClearanceSpec | None:
        """The clearance spec behind this limit state (recorded in every result)."""
        return self.error_model.clearances.spec

    @property
    def rows(self) -> np.ndarray:
        """``(3, 6n)`` rows of the error map that ``e_T`` measures."""
        return self.error_model.matrix[COMPONENTS[self.component]]

    @property
    def actuator_rows(self) -> np.ndarray:
        """``(3, n_a)`` rows of the actuator map that ``e_T`` measures."""
        return self.error_model.actuator_matrix[COMPONENTS[self.component]]

    @property
    def angle_indices(self) -> np.ndarray:
        """Positions in ``u`` of the normals that move the clearance angles ``g_j`` (one
        per joint; with a shared ``xi`` that normal moves the joint's magnitudes too)."""
        return self.clearances.angle_positions

    def _require_conditional(self, name: str) -> None:
        xi = self.clearances.xi
        if xi != "independent":
            raise NoConditionalStructureError(
                f"{name} is not available with clearance xi={xi!r}: one normal moves a joint's "
                "angle and its magnitudes together, so the error is not Gaussian given the "
                "angles; use method 'mc', 'is', 'form' or 'sorm' (or xi='independent')"
            )

    @property
    def angle_periods(self) -> np.ndarray:
        """Period in ``u`` of each clearance angle's standard normal, ``(n,)``.

        ``g = gamma (1 + cov u)`` enters only through ``cos g`` and ``sin g``, so the
        conditional law of the error repeats every ``2 pi / |gamma cov|`` in ``u``
        (6 for the paper's ``gamma = pi``, ``cov = 1/3``; ``inf`` for ``cov = 0``).
        """
        self._require_conditional("angle_periods")
        res = self.clearances
        step = np.abs(res.means[:, 2] * res.cov)
        with np.errstate(divide="ignore"):
            return np.where(step > 0.0, 2.0 * np.pi / step, np.inf)

    @property
    def gaussian_indices(self) -> np.ndarray:
        """Positions in ``u`` of the inputs the error is linear in, given the angles."""
        self._require_conditional("gaussian_indices")
        mask = np.ones(self.dim, dtype=bool)
        mask[self.angle_indices] = False
        return np.flatnonzero(mask)

    # -- values ----------------------------------------------------------------
    @cached_property
    def _folded(self) -> tuple[np.ndarray, ...]:
        """The error map with the clearance means and covs folded in (fast path).

        ``err = [w1 c, w1 s, w3 c, w3 s] @ K + u @ G + const`` with ``w = 1 + cov xi``,
        ``c, s = cos g, sin g``: only the angles need the non-linear part.
        """
        res = self.clearances
        n = res.n_joints
        b = self.rows.reshape(3, n, 6)
        m, k = res.means, res.means * res.cov[:, None]
        kmat = np.concatenate(
            [
                (b[:, :, 0] * m[:, 1]).T,
                (b[:, :, 1] * m[:, 1]).T,
                (b[:, :, 3] * m[:, 3]).T,
                (b[:, :, 4] * m[:, 3]).T,
            ]
        )
        gmat = np.zeros((5 * n + len(res.actuated_names), 3))
        gmat[5 * np.arange(n)] = (b[:, :, 2] * k[:, 0]).T
        gmat[5 * np.arange(n) + 4] = (b[:, :, 5] * k[:, 4]).T
        gmat[5 * n :] = (self.actuator_rows * res.sigma_q).T
        const = (b[:, :, 2] * m[:, 0] + b[:, :, 5] * m[:, 4]).sum(axis=1)
        return kmat, gmat, const, m[:, 2].copy(), k[:, 2].copy(), res.cov.copy()

    def errors(self, u: np.ndarray) -> np.ndarray:
        """The measured error vector ``(N, 3)`` for ``u`` of shape ``(N, dim)``."""
        u = self.clearances.expand(np.atleast_2d(np.asarray(u, dtype=float)))
        kmat, gmat, const, g_mean, g_scale, cov = self._folded
        n = self.clearances.n_joints
        x = u[:, : 5 * n].reshape(u.shape[0], n, 5)
        g = x[:, :, 2] * g_scale
        g += g_mean
        c, s = np.cos(g), np.sin(g)
        w1 = x[:, :, 1] * cov
        w1 += 1.0
        w3 = x[:, :, 3] * cov
        w3 += 1.0
        feats = np.empty((u.shape[0], 4, n))  # [w1 c, w1 s, w3 c, w3 s] side by side, filled in place
        np.multiply(w1, c, out=feats[:, 0])
        np.multiply(w1, s, out=feats[:, 1])
        np.multiply(w3, c, out=feats[:, 2])
        np.multiply(w3, s, out=feats[:, 3])
        out = feats.reshape(u.shape[0], 4 * n) @ kmat
        out += u @ gmat
        out += const
        return out

    def conditional_affine(self, angle_u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Given the angles' normals ``angle_u`` ``(N, n)``, ``errors(u) = mean + jac @ u``
        exactly: ``mean`` ``(N, 3)`` and ``jac`` ``(N, 3, dim)`` (zero in the angle columns).
        The pieces of :meth:`conditional_gaussian` (``cov = jac jac^T``), for drawing ``u``
        given the error (:mod:`pinclear.reliability.control_variate`)."""
        self._require_conditional("conditional_affine")
        kmat, gmat, const, g_mean, g_scale, cov = self._folded
        n = self.clearances.n_joints
        g = np.atleast_2d(np.asarray(angle_u, dtype=float)) * g_scale + g_mean
        c, s = np.cos(g), np.sin(g)
        mean = np.concatenate([c, s, c, s], axis=1) @ kmat + const
        jac = np.broadcast_to(gmat.T, (g.shape[0], *gmat.T.shape)).copy()
        k = kmat.reshape(4, n, 3)
        jac[:, :, 5 * np.arange(n) + 1] = (c[:, :, None] * k[0] + s[:, :, None] * k[1]).transpose(
            0, 2, 1
        ) * cov
        jac[:, :, 5 * np.arange(n) + 3] = (c[:, :, None] * k[2] + s[:, :, None] * k[3]).transpose(
            0, 2, 1
        ) * cov
        return mean, jac

    def e_t(self, u: np.ndarray) -> np.ndarray:
        """Performance ``e_T(u)`` ``(N,)``."""
        return np.linalg.norm(self.errors(u), axis=1)

    def value(self, u: np.ndarray) -> np.ndarray:
        """``g(u) = e_max - e_T(u)``; failure where ``g < 0``. Shape ``(N,)``."""
        return self.e_max - self.e_t(u)

    # -- derivatives -----------------------------------------------------------
    def _screw_jacobian(self, u: np.ndarray) -> np.ndarray:
        """``d de / d xi`` per joint: ``(n, 6, 5)`` at one point ``u`` (dim,), on the
        five-per-joint layout."""
        res = self.clearances
        n = res.n_joints
        scale = res.means * res.cov[:, None]  # dp_k / dxi_k
        p = res.parameters(u)
        c, s = np.cos(p[:, 2]), np.sin(p[:, 2])
        d = np.zeros((n, 6, 5))
        d[:, 2, 0] = scale[:, 0]
        d[:, 0, 1] = scale[:, 1] * c
        d[:, 1, 1] = scale[:, 1] * s
        d[:, 0, 2] = -scale[:, 2] * p[:, 1] * s
        d[:, 1, 2] = scale[:, 2] * p[:, 1] * c
        d[:, 3, 2] = -scale[:, 2] * p[:, 3] * s
        d[:, 4, 2] = scale[:, 2] * p[:, 3] * c
        d[:, 3, 3] = scale[:, 3] * c
        d[:, 4, 3] = scale[:, 3] * s
        d[:, 5, 4] = scale[:, 4]
        return d

    def error_jacobian(self, u: np.ndarray) -> np.ndarray:
        """``d errors / d u``: ``(3, dim)`` at one point ``u``."""
        u = np.asarray(u, dtype=float).ravel()
        res = self.clearances
        n = res.n_joints
        d = self._screw_jacobian(u)
        b = self.rows.reshape(3, n, 6)
        jac = np.zeros((3, 5 * n + len(res.actuated_names)))
        jac[:, : 5 * n] = np.einsum("rjk,jkl->rjl", b, d).reshape(3, 5 * n)
        if self.actuator_rows.shape[1]:
            jac[:, 5 * n :] = self.actuator_rows * res.sigma_q
        return res.contract(jac)

    def gradient(self, u: np.ndarray) -> np.ndarray:
        """``grad g(u)`` ``(dim,)`` (exact, from the chain rule)."""
        u = np.asarray(u, dtype=float).ravel()
        e = self.errors(u[None])[0]
        norm = np.linalg.norm(e)
        jac = self.error_jacobian(u)
        if norm == 0.0:
            return np.zeros(self.dim)
        return -(e @ jac) / norm

    def hessian(self, u: np.ndarray) -> np.ndarray:
        """``Hess g(u)`` ``(dim, dim)`` (exact)."""
        u = np.asarray(u, dtype=float).ravel()
        res = self.clearances
        n = res.n_joints
        e = self.errors(u[None])[0]
        norm = np.linalg.norm(e)
        jac = self.error_jacobian(u)
        if norm == 0.0:
            raise InvalidParameterError("the Hessian of e_T is undefined where the error is zero")
        # second derivatives of the screws: only within a joint, only via the angle
        scale = res.means * res.cov[:, None]
        p = res.parameters(u)
        c, s = np.cos(p[:, 2]), np.sin(p[:, 2])
        b = self.rows.reshape(3, n, 6)
        w = np.einsum("r,rjk->jk", e, b)  # e^T B_j, (n, 6)
        size = 5 * n + len(res.actuated_names)
        second = np.zeros((size, size))
        for j in range(n):
            h = np.zeros((5, 5))
            s1, s2, s3 = scale[j, 1], scale[j, 2], scale[j, 3]
            # d2/dxi1 dxi2 of [p1 c, p1 s] = s1 s2 [-s, c]
            h[1, 2] = h[2, 1] = s1 * s2 * (w[j, 0] * -s[j] + w[j, 1] * c[j])
            # d2/dxi3 dxi2 of [p3 c, p3 s]
            h[3, 2] = h[2, 3] = s3 * s2 * (w[j, 3] * -s[j] + w[j, 4] * c[j])
            # d2/dxi2^2
            h[2, 2] = s2**2 * (
                -p[j, 1] * (w[j, 0] * c[j] + w[j, 1] * s[j]) - p[j, 3] * (w[j, 3] * c[j] + w[j, 4] * s[j])
            )
            second[5 * j : 5 * j + 5, 5 * j : 5 * j + 5] = h
        if res.expansion_index is not None:
            second = res.expansion_matrix.T @ second @ res.expansion_matrix
        je = jac.T @ e
        hess_et = (jac.T @ jac + second) / norm - np.outer(je, je) / norm**3
        return -hess_et

    # -- conditional structure (exact method) ------------------------------------
    @property
    def conditional_gaussian(self):
        """``conditional_gaussian(angle_u) -> (mean (N, 3), cov (N, 3, 3))``: the error's
        law given the clearance angles (absent with a shared ``xi``; see
        :meth:`_conditional_gaussian`)."""
        self._require_conditional("conditional_gaussian")
        return self._conditional_gaussian

    @cached_property
    def _conditional_pieces(self) -> tuple[np.ndarray, ...]:
        """Angle-independent parts of :meth:`conditional_gaussian`, computed once.

        With ``c, s = cos g_j, sin g_j`` the mean is ``m0 + [c, s] @ Mcs`` and the
        covariance ``C0 + [c^2, s^2, c s] @ Ccs`` (each joint's radial columns
        ``(B0 c + B1 s) sd`` contribute ``c^2 B0 B0^T + s^2 B1 B1^T + c s (B0 B1^T +
        B1 B0^T)`` times ``sd^2``; axial columns and actuators do not depend on g).
        """
        res = self.clearances
        n = res.n_joints
        b = self.rows.reshape(3, n, 6)
        m = res.means
        sd = res.means * res.cov[:, None]
        mean0 = (b[:, :, 2] * m[:, 0] + b[:, :, 5] * m[:, 4]).sum(axis=1)
        mcs = np.concatenate(
            [(b[:, :, 0] * m[:, 1] + b[:, :, 3] * m[:, 3]).T, (b[:, :, 1] * m[:, 1] + b[:, :, 4] * m[:, 3]).T]
        )  # (2n, 3)
        cov0 = np.zeros((3, 3))
        for k, col in ((2, 0), (5, 4)):  # axial rotation and shift: constant columns
            v = b[:, :, k] * sd[:, col]
            cov0 += v @ v.T
        if self.actuator_rows.shape[1]:
            a = self.actuator_rows * res.sigma_q
            cov0 += a @ a.T
        cc, ss, cs = (np.zeros((n, 3, 3)) for _ in range(3))
        for k0, k1, col in ((0, 1, 1), (3, 4, 3)):  # radial tilt and radial shift
            u0 = (b[:, :, k0] * sd[:, col]).T  # (n, 3)
            u1 = (b[:, :, k1] * sd[:, col]).T
            cc += np.einsum("ja,jb->jab", u0, u0)
            ss += np.einsum("ja,jb->jab", u1, u1)
            cs += np.einsum("ja,jb->jab", u0, u1) + np.einsum("ja,jb->jab", u1, u0)
        ccs = np.concatenate([cc, ss, cs]).reshape(3 * n, 9)
        return mean0, mcs, cov0, ccs

    def _conditional_gaussian(self, angle_u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Mean ``(N, 3)`` and covariance ``(N, 3, 3)`` of the error given the angles.

        Given the clearance angles ``g_j`` (through their standard normals
        ``angle_u``, ``(N, n)``), every screw is affine in the other four Gaussian
        parameters of its joint, and the actuator errors are Gaussian: the error is
        Gaussian.
        """
        res = self.clearances
        angle_u = np.atleast_2d(np.asarray(angle_u, dtype=float))
        g = res.angles(angle_u)  # (N, n)
        c, s = np.cos(g), np.sin(g)
        mean0, mcs, cov0, ccs = self._conditional_pieces
        mean = np.concatenate([c, s], axis=1) @ mcs + mean0
        cov = (np.concatenate([c * c, s * s, c * s], axis=1) @ ccs).reshape(-1, 3, 3) + cov0
        return mean, cov

"""Small analytic limit states (the protocol: dim, e_max, value, gradient, hessian)."""

from __future__ import annotations

import numpy as np
from scipy import integrate
from scipy.stats import norm


class Linear:
    """g = beta - a . u with a unit vector a: p_f = Phi(-beta) exactly."""

    clearance = None  # not built from a clearance spec

    def __init__(self, beta: float, a, e_max: float = 1.0):
        self.a = np.asarray(a, float) / np.linalg.norm(a)
        self.beta = beta
        self.dim = self.a.size
        self.e_max = e_max

    def value(self, u):
        return self.e_max * (self.beta - np.atleast_2d(u) @ self.a)

    def gradient(self, u):
        return -self.e_max * self.a.copy()

    def hessian(self, u):
        return np.zeros((self.dim, self.dim))


class Paraboloid:
    """g = scale * (beta - u_0 + 0.5 sum_j kappa_j u_j^2): curvatures kappa_j at beta e_0."""

    clearance = None  # not built from a clearance spec

    def __init__(self, beta: float, kappa, scale: float = 1.0):
        self.beta = beta
        self.kappa = np.asarray(kappa, float)
        self.dim = 1 + self.kappa.size
        self.scale = scale
        self.e_max = scale

    def value(self, u):
        u = np.atleast_2d(u)
        return self.scale * (self.beta - u[:, 0] + 0.5 * (u[:, 1:] ** 2) @ self.kappa)

    def gradient(self, u):
        u = np.asarray(u, float)
        return self.scale * np.concatenate([[-1.0], self.kappa * u[1:]])

    def hessian(self, u):
        h = np.zeros((self.dim, self.dim))
        h[1:, 1:] = np.diag(self.kappa)
        return self.scale * h

    def exact_equal_kappa(self) -> float:
        """``P(u_0 > beta + kappa/2 chi^2_{n-1})`` when all kappa are equal (>= 0)."""
        from scipy.stats import chi2

        k = float(self.kappa[0])
        n1 = self.kappa.size
        val, _ = integrate.quad(
            lambda y: norm.sf(self.beta + 0.5 * k * y) * chi2.pdf(y, n1),
            0,
            np.inf,
            epsabs=0,
            epsrel=1e-10,
            limit=200,
        )
        return val


class EllipticCylinder:
    """g = e - sqrt((s1 u_0)^2 + (s2 u_1)^2), failure outside an elliptic cylinder.

    CONVENTIONS 8's geometry in miniature (with ``s1 > s2``): two design points
    ``+-(e/s1) e_0``, curvature ``-s2^2/(s1 e)`` along ``e_1`` (towards the origin),
    zero along the remaining axes.
    """

    clearance = None  # not built from a clearance spec

    def __init__(self, s1: float, s2: float, e: float = 1.0, dim: int = 4):
        self.d = np.zeros(dim)
        self.d[0], self.d[1] = s1**2, s2**2
        self.s1, self.s2, self.e = s1, s2, e
        self.dim = dim
        self.e_max = e

    def value(self, u):
        u = np.atleast_2d(u)
        return self.e - np.sqrt((u * u) @ self.d)

    def gradient(self, u):
        u = np.asarray(u, float)
        r = np.sqrt(u @ (self.d * u))
        return np.zeros(self.dim) if r == 0 else -(self.d * u) / r

    def hessian(self, u):
        u = np.asarray(u, float)
        r = np.sqrt(u @ (self.d * u))
        du = self.d * u
        return -(np.diag(self.d) / r - np.outer(du, du) / r**3)

    @property
    def beta(self) -> float:
        return self.e / self.s1

    def exact(self) -> float:
        """``P(s1^2 X^2 + s2^2 Y^2 > e^2)`` by one-dimensional quadrature."""
        a = self.e / self.s1

        def inner(x):
            return 2.0 * norm.sf(np.sqrt(max(self.e**2 - (self.s1 * x) ** 2, 0.0)) / self.s2)

        val, _ = integrate.quad(lambda x: norm.pdf(x) * inner(x), -a, a, epsabs=0, epsrel=1e-11, limit=200)
        return val + 2.0 * norm.sf(a)

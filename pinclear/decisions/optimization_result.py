"""The result of a design optimisation: the optimum, its verdict, history and figure."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .._serialize import to_jsonable

__all__ = ["OptimizationResult"]


@dataclass(frozen=True)
class OptimizationResult:
    """The optimum of :func:`optimize` and how it was reached.

    Attributes:
        variables: Variable name -> value at the optimum.
        objective: Objective at the optimum (common random numbers).
        gri, gci: At the optimum (common random numbers).
        gri_std_error: Standard error of ``gri`` on those numbers.
        verification: ``{"gri", "gri_std_error", "gci", "seed", "n_samples"}`` re-estimated
            with batched Monte Carlo at a fresh seed.
        n_evaluations: Objective evaluations.
        history: ``(k, d + 3)`` rows ``[values..., objective, gri, gci]`` per evaluation.
        sweep: For the 3R family: the brute-force sweep's rows ``{t, gri, gci}`` and its best.
        success, message: From the optimiser.
        seconds: Wall time in [s].
        start_objective: Objective at the starting design (common random numbers).
        failure: Why the optimum is not a result (did not converge, not better than
            the starting design), or None.
        frame: The end-effector frame the optimum's mechanism measures ("" if unknown).
        clearance: The clearance spec of the optimum's mechanism
            (:meth:`~pinclear.clearance.ClearanceSpec.to_dict`; the paper's defaults when it
            has none), or None. ``frame`` and ``clearance`` are not in :meth:`to_dict`: a
            result document's header carries them.
    """

    variables: dict
    objective: float
    gri: float
    gci: float
    gri_std_error: float
    verification: dict
    n_evaluations: int
    history: np.ndarray = field(repr=False)
    names: tuple[str, ...] = ()
    sweep: dict | None = None
    success: bool = True
    message: str = ""
    seconds: float = 0.0
    start_objective: float | None = None
    failure: str | None = None
    frame: str = ""
    clearance: dict | None = None

    @property
    def converged(self) -> bool:
        """True when the optimum is a result: converged and better than the start."""
        return self.failure is None

    def _json_fields(self) -> dict:
        """The JSON shape: the history as one record per evaluation, ``converged`` derived,
        ``names`` left out (they key the history's records)."""
        return {
            "variables": self.variables,
            "objective": self.objective,
            "gri": self.gri,
            "gri_std_error": self.gri_std_error,
            "gci": self.gci,
            "verification": self.verification,
            "n_evaluations": self.n_evaluations,
            "history": [
                dict(zip([*self.names, "objective", "gri", "gci"], r, strict=True))
                for r in self.history.tolist()
            ],
            "sweep": self.sweep,
            "converged": self.converged,
            "failure": self.failure,
            "start_objective": self.start_objective,
            "success": self.success,
            "message": self.message,
            "seconds": self.seconds,
        }

    def to_dict(self) -> dict:
        """JSON-friendly dictionary."""
        return to_jsonable(self)

    def plot(self, path) -> None:
        """Convergence plot: objective per evaluation and the best so far."""
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        obj = self.history[:, len(self.names)]
        fig, axes = plt.subplots(1, 2, figsize=(9.6, 3.8))
        state = "converged" if self.converged else "NOT converged"
        fig.suptitle(
            f"Design optimisation: {self.n_evaluations} evaluations, {state}; optimum "
            + ", ".join(f"{k} = {v:.4g} m" for k, v in self.variables.items())
        )
        axes[0].plot(np.arange(1, obj.size + 1), obj, "o-", ms=3, label="evaluated")
        axes[0].plot(np.arange(1, obj.size + 1), np.minimum.accumulate(obj), "k--", label="best so far")
        if np.all(obj > 0):
            axes[0].set_yscale("log")
            axes[1].set_yscale("log")
        axes[0].set_xlabel("evaluation")
        axes[0].set_ylabel("objective (common random numbers)")
        axes[0].legend()
        x = self.history[:, 0]
        dots = axes[1].scatter(
            x, obj, c=np.arange(1, obj.size + 1), cmap="viridis", s=14, label="optimiser's evaluations"
        )
        fig.colorbar(dots, ax=axes[1], label="evaluation number (dot colour)")
        if self.sweep is not None:
            rows = self.sweep["rows"]
            axes[1].plot([r["t"] for r in rows], [r["objective"] for r in rows], "r-", lw=1, label="sweep")
        axes[1].set_xlabel(f"{self.names[0]} [m]")
        axes[1].set_ylabel("objective")
        axes[1].legend()
        fig.tight_layout()
        fig.savefig(path, dpi=110)
        plt.close(fig)

"""The tuning of the MPC (11): the weights Q, R of the cost (11a) and the horizon N."""

from __future__ import annotations

import numbers
from dataclasses import dataclass

import numpy as np


def _weights(value, name: str) -> tuple[float, ...]:
    try:
        w = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as err:
        raise ValueError(f"Tuning.{name} must be a sequence of numbers, got {value!r}") from err
    if w.ndim != 1 or w.size == 0:
        raise ValueError(f"Tuning.{name} must be a non-empty 1-D sequence (the diagonal of "
                         f"{name}), got shape {w.shape}")
    if not np.isfinite(w).all():
        raise ValueError(f"Tuning.{name} must be finite, got {tuple(w)}")
    return tuple(float(x) for x in w)


@dataclass(frozen=True)
class Tuning:
    """Weights of the cost (11a) and the horizon N.

    Q and R are the diagonals of the weight matrices. Q >= 0 (entrywise: Q is positive
    semidefinite, a state may be left unweighted) and R > 0 (H of the QP is then positive
    definite and its optimum unique). Their lengths are checked against the model by
    :class:`~softland.mpc.CondensedQP`, which also refuses a (Q, A) whose DARE has no
    stabilizing solution.

    Raises
    ------
    ValueError
        If N is not an integer >= 1, or Q, R are not finite 1-D sequences with Q >= 0 and
        R > 0.

    Examples
    --------
    >>> Tuning("slow", (1.0, 0.0), (0.5,), 10).matrices()[1]
    array([[0.5]])
    """

    name: str
    Q: tuple[float, ...]
    R: tuple[float, ...]
    N: int

    def __post_init__(self) -> None:
        if not isinstance(self.N, numbers.Integral) or isinstance(self.N, bool) or self.N < 1:
            raise ValueError(f"Tuning.N (the horizon) must be an integer >= 1, got {self.N!r}")
        Q, R = _weights(self.Q, "Q"), _weights(self.R, "R")
        if min(Q) < 0.0:
            raise ValueError(f"Tuning.Q must be >= 0 (a positive semidefinite weight), got {Q}")
        if min(R) <= 0.0:
            raise ValueError(f"Tuning.R must be > 0 (a positive definite weight), got {R}")
        object.__setattr__(self, "Q", Q)
        object.__setattr__(self, "R", R)
        object.__setattr__(self, "N", int(self.N))

    def matrices(self) -> tuple[np.ndarray, np.ndarray]:
        """The diagonal weight matrices (Q, R) of (11a)."""
        return np.diag(self.Q), np.diag(self.R)

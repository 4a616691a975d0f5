"""The tuning of the MPC (11): the weights Q, R of the cost (11a) and the horizon N."""

from __future__ import annotations

import numbers
from dataclasses import dataclass

import numpy as np


def _weight(value, name: str) -> np.ndarray:
    """A weight as a square matrix: a 1-D sequence is its diagonal."""
    try:
        w = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as err:
        raise ValueError(f"Tuning.{name} must be numbers (a diagonal or a matrix), "
                         f"got {value!r}") from err
    if w.ndim == 1 and w.size:
        w = np.diag(w)
    if w.ndim != 2 or w.shape[0] != w.shape[1] or w.size == 0:
        raise ValueError(f"Tuning.{name} must be a non-empty diagonal (1-D) or a square "
                         f"matrix, got shape {w.shape}")
    if not np.isfinite(w).all():
        raise ValueError(f"Tuning.{name} must be finite, got {w.tolist()}")
    if not np.allclose(w, w.T, rtol=0.0, atol=1e-12 * max(1.0, np.abs(w).max())):
        raise ValueError(f"Tuning.{name} must be symmetric, got {w.tolist()}")
    return (w + w.T) / 2.0


def _frozen(w: np.ndarray):
    """The hashable form stored: the diagonal for a diagonal weight, else the rows."""
    if np.count_nonzero(w - np.diag(np.diag(w))) == 0:
        return tuple(float(x) for x in np.diag(w))
    return tuple(tuple(float(x) for x in row) for row in w)


@dataclass(frozen=True)
class Tuning:
    """Weights of the cost (11a) and the horizon N.

    Q and R are given as matrices or as their diagonals (1-D); a diagonal weight is stored
    as its diagonal (a tuple of floats), any other as its rows (a tuple of tuples), so a
    tuning is hashable and a diagonal one keys a cache by its diagonal. Q is positive semidefinite
    (a state may be left unweighted), R positive definite (H of the QP is then positive
    definite and its optimum unique). Their sizes are checked against the model by
    :class:`~softland.mpc.CondensedQP`, which also refuses a (Q, A) whose DARE has no
    stabilizing solution. ``name`` labels the tuning in logs and errors, nothing else.

    Raises
    ------
    ValueError
        If N is not an integer >= 1, or Q, R are not finite symmetric weights with
        Q >= 0 and R > 0 (eigenvalues, to 1e-12 relative).

    Examples
    --------
    >>> Tuning((1.0, 0.0), (0.5,), 10).matrices()[1]
    array([[0.5]])
    >>> Tuning([[2.0, 1.0], [1.0, 2.0]], [0.1], 5, name="coupled").Q
    ((2.0, 1.0), (1.0, 2.0))
    """

    Q: tuple
    R: tuple
    N: int
    name: str = ""

    def __post_init__(self) -> None:
        if not isinstance(self.N, numbers.Integral) or isinstance(self.N, bool) or self.N < 1:
            raise ValueError(f"Tuning.N (the horizon) must be an integer >= 1, got {self.N!r}")
        if not isinstance(self.name, str):
            raise ValueError(f"Tuning.name must be a str, got {self.name!r}")
        Q, R = _weight(self.Q, "Q"), _weight(self.R, "R")
        eq, er = np.linalg.eigvalsh(Q), np.linalg.eigvalsh(R)
        if eq.min() < -1e-12 * max(1.0, eq.max()):
            raise ValueError(f"Tuning.Q must be positive semidefinite, got eigenvalues "
                             f"{eq.tolist()}")
        if er.min() <= 1e-12 * max(1.0, er.max()):
            raise ValueError(f"Tuning.R must be positive definite, got eigenvalues "
                             f"{er.tolist()}")
        object.__setattr__(self, "Q", _frozen(Q))
        object.__setattr__(self, "R", _frozen(R))
        object.__setattr__(self, "N", int(self.N))

    @property
    def n(self) -> int:
        """The state dimension Q weights."""
        return len(self.Q)

    @property
    def m(self) -> int:
        """The input dimension R weights."""
        return len(self.R)

    def matrices(self) -> tuple[np.ndarray, np.ndarray]:
        """The weight matrices (Q, R) of (11a)."""
        return tuple(np.diag(w) if np.ndim(w) == 1 else np.array(w, dtype=float)
                     for w in (self.Q, self.R))

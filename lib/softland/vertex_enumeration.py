"""Exact vertex enumeration of a bounded polyhedron {x : A x <= b} by adjacency pivots.

Qhull's halfspace intersection lists the vertices of a polytope in floating point and
merges those that nearly coincide or sit on a nearly straight edge: on the case study's
C (541 rows in R^3) it listed 929 of the 1,076 vertices of C's rows. A certificate that
checks a vertex list needs a list that cannot miss one, so :func:`enumerate_vertices`
decides everything in exact arithmetic:

1. Every float of ``A`` and ``b`` is a dyadic rational; row i is scaled by the power of
   two (and divided by the gcd) that makes it a row of Python integers, which is the
   same half-space exactly.
2. A start vertex: a float LP optimum in a fixed generic direction; n rows with the
   smallest residuals there are solved exactly (Cramer's rule on integers) until the
   solution satisfies every row exactly. A feasible point where n linearly
   independent rows are active is a vertex by definition, whatever the LP's accuracy.
3. Adjacency pivots. At a vertex v with exactly active rows I (any number >= n), the
   edges leave along the extreme rays of the tangent cone {d : H_I d <= 0}; each is
   orthogonal to n - 1 linearly independent rows of I, so the candidates are the
   generalized cross products of the (n - 1)-subsets of I, kept when H_I d <= 0 (or
   H_I d >= 0, with d reversed). An exact ratio test over all rows gives the
   neighbour; no blocking row means the polyhedron is unbounded (an error).
4. The graph of a polytope is connected, so the closure of the start vertex under
   these pivots is the whole vertex set.

Floats enter only as a filter whose error is bounded (the ratio test, see
:func:`_argmin_ratio`) and as the search order of the start vertex; no decision depends
on a tolerance. Cost: ~1 ms per vertex for n = 3 (the case study's C in ~1-2 s).
"""

from __future__ import annotations

import itertools
import time
from dataclasses import dataclass
from math import gcd

import numpy as np
from scipy.optimize import linprog
from scipy.spatial import cKDTree

from softland.polyhedra import GeometryError

#: Method name recorded in certificates.
METHOD = "exact adjacency pivots on the rows (rational arithmetic)"

#: Relative width of the float pre-filter of the ratio test. Not a tolerance: a float
#: ratio of two correctly rounded integers is within 4u (u = 2^-53) of the exact ratio,
#: so the exact minimum is always among the entries within 1 + 9u of the smallest
#: float; 2^-40 is far wider than that and still keeps the exact comparisons to a few.
_RATIO_FILTER = 2.0 ** -40

#: Relative error bound, per term, of a float dot product of converted integers: with
#: n terms, |fl(K - H x) - (K - H x)| <= (n + 8) 2^-52 (|K| + |H| |x|) covers the
#: conversions of H, K and x to floats (2^-53 each) and the n + 1 roundings of the sum
#: (Higham's gamma_{n+1}), with room for the rounding of the bound itself.
_FLOAT_BOUND = 2.0 ** -52

#: Rows tried for the start vertex: the n + k smallest residuals at the LP optimum, for
#: k = 3, 6, 12, 24 (only a search order: every candidate is checked exactly).
_START_WINDOWS = (3, 6, 12, 24)


@dataclass(frozen=True, eq=False)
class VertexEnumeration:
    """The vertex set of {x : A x <= b}, found exactly.

    Attributes
    ----------
    exact : list of tuple of int
        Each vertex as (N_1, ..., N_n, d) in lowest terms, d > 0: x = N / d exactly.
    vertices : (k, n) array
        Each vertex rounded to floats (each coordinate correctly rounded).
    degenerate : int
        Vertices where more than n rows are active (exactly).
    max_active : int
        Largest number of rows active at one vertex.
    seconds : float
        Wall time of the enumeration.
    method : str
        How the vertices were found (:data:`METHOD`).
    """

    exact: list
    vertices: np.ndarray
    degenerate: int
    max_active: int
    seconds: float
    method: str = METHOD

    def to_json(self) -> dict[str, object]:
        """Method, counts and timing (not the vertices) as JSON."""
        return {"method": self.method, "vertices": len(self.exact), "complete": True,
                "degenerate_vertices": self.degenerate, "max_active_rows": self.max_active,
                "seconds": self.seconds}

    def compare(self, listed: np.ndarray | None, radius: float) -> dict[str, object] | None:
        """How a float vertex list (e.g. Qhull's) compares with the exact vertex set.

        Each listed point is matched to its nearest exact vertex if it lies within
        ``radius * max(1, max |x|)`` of it. ``missed``: exact vertices no listed point is
        matched to; ``missed_apart``: those of them with no listed point within the
        radius at all (not a near-duplicate that the list merged, a vertex it lacks);
        ``merged``: listed points matched to an exact vertex another listed point already
        took; ``not_vertices``: listed points near no exact vertex. ``complete``: the list
        is the vertex set one to one. A statement about the list, not a verdict on the set.
        """
        if listed is None:
            return None
        listed = np.asarray(listed, dtype=float).reshape(-1, self.vertices.shape[1])
        scale = max(1.0, float(np.max(np.abs(self.vertices))))
        r = radius * scale
        if len(listed) == 0:
            matched, near_listed = np.zeros(0, dtype=int), np.full(len(self.vertices), np.inf)
            ok = np.zeros(0, dtype=bool)
        else:
            dist, matched = cKDTree(self.vertices).query(listed)
            ok = dist <= r
            near_listed, _ = cKDTree(listed).query(self.vertices)
        taken = np.unique(matched[ok])
        missed = len(self.vertices) - len(taken)
        merged = int(np.sum(ok)) - len(taken)
        not_vertices = int(np.sum(~ok))
        return {"listed": len(listed), "complete": missed == merged == not_vertices == 0,
                "missed": missed, "missed_apart": int(np.sum(near_listed > r)),
                "merged": merged, "not_vertices": not_vertices, "match_radius": r}


# -- integer rows, exact points ----------------------------------------------------------

def _integer_rows(A: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rows [H_i, K_i] of integers with H_i x <= K_i the same half-space as A_i x <= b_i."""
    H, K = [], []
    for row in np.hstack([A, b[:, None]]).tolist():
        pairs = [x.as_integer_ratio() for x in row]
        e = max(q.bit_length() - 1 for _, q in pairs)  # every q is a power of two
        ints = [p << (e - (q.bit_length() - 1)) for p, q in pairs]
        g = 0
        for x in ints:
            g = gcd(g, x)
        ints = [x // g for x in ints] if g > 1 else ints
        H.append(ints[:-1])
        K.append(ints[-1])
    return np.array(H, dtype=object).reshape(len(K), -1), np.array(K, dtype=object)


def _det(M: list[list[int]]) -> int:
    """Determinant of a square integer matrix (Bareiss, fraction-free)."""
    M = [list(r) for r in M]
    n, sign, prev = len(M), 1, 1
    for k in range(n - 1):
        if M[k][k] == 0:
            swap = next((i for i in range(k + 1, n) if M[i][k] != 0), None)
            if swap is None:
                return 0
            M[k], M[swap] = M[swap], M[k]
            sign = -sign
        for i in range(k + 1, n):
            for j in range(k + 1, n):
                M[i][j] = (M[i][j] * M[k][k] - M[i][k] * M[k][j]) // prev
        prev = M[k][k]
    return sign * M[n - 1][n - 1] if n else 1


def _cross(rows: np.ndarray) -> list[int]:
    """Generalized cross product of n - 1 integer rows in Z^n (0 if they are dependent)."""
    R = [list(r) for r in rows]
    n = len(R) + 1
    return [(-1) ** c * _det([r[:c] + r[c + 1:] for r in R]) for c in range(n)]


def lowest_terms(N, d) -> tuple[int, ...]:
    """The point N / d in lowest terms with d > 0."""
    vals = [int(x) for x in N] + [int(d)]
    if vals[-1] < 0:
        vals = [-x for x in vals]
    g = 0
    for x in vals:
        g = gcd(g, x)
    return tuple(x // g for x in vals)


def _direction(d) -> tuple[int, ...]:
    """A direction in lowest terms (sign kept)."""
    g = 0
    for x in d:
        g = gcd(g, int(x))
    return tuple(int(x) // g for x in d)


def _argmin_ratio(s: np.ndarray, g: np.ndarray) -> int:
    """Index of the exact minimum of s / g over integers s >= 0, g > 0.

    The float ratios pre-filter the candidates (see :data:`_RATIO_FILTER`); the
    candidates are then compared exactly. Falls back to exact comparison of all entries
    if the integers do not fit a float.
    """
    try:
        f = s.astype(float) / g.astype(float)
        low = float(f.min())
        cand = (np.flatnonzero(f <= low * (1.0 + _RATIO_FILTER))
                if np.isfinite(low) and low > 1e-300 else np.arange(len(s)))
    except OverflowError:
        cand = np.arange(len(s))
    best = int(cand[0])
    for k in cand[1:]:
        if s[k] * g[best] < s[best] * g[k]:
            best = int(k)
    return best


class _Rows:
    """The integer rows H x <= K and the exact operations of the pivoting.

    With ``filtered`` (the default), the row-wide products H x and H d are first
    evaluated in floats with a rigorous error bound (:data:`_FLOAT_BOUND`); exact integer
    arithmetic is then needed only for the rows the bound cannot decide (the active
    ones, nearly active ones and the few candidates of a ratio test). Without it every
    row is evaluated exactly (the reference the tests compare with).
    """

    def __init__(self, A: np.ndarray, b: np.ndarray, filtered: bool = True):
        self.H, self.K = _integer_rows(A, b)
        self.n = A.shape[1]
        self.Hlist = [list(r) for r in self.H]
        try:
            self.Hf = self.H.astype(float)
            self.Kf = self.K.astype(float)
        except OverflowError:  # integers beyond the float range: exact rows only
            filtered = False
        self.filtered = filtered and bool(np.all(np.isfinite(self.Hf))
                                          and np.all(np.isfinite(self.Kf)))
        if self.filtered:
            self.Habs, self.Kabs = np.abs(self.Hf), np.abs(self.Kf)
            self.eps = (self.n + 8) * _FLOAT_BOUND

    def slack(self, key) -> np.ndarray:
        """K d - H N at the point N / d: sign of K - H x, exactly."""
        return self.K * key[-1] - self.H.dot(np.array(key[:-1], dtype=object))

    def _slack_rows(self, key, rows) -> np.ndarray:
        return self.K[rows] * key[-1] - self.H[rows].dot(np.array(key[:-1], dtype=object))

    def solve(self, rows) -> tuple[int, ...] | None:
        """The point where the n rows ``rows`` are active, or None if they are dependent."""
        Hs = [self.Hlist[r] for r in rows]
        det = _det(Hs)
        if det == 0:
            return None
        N = []
        for c in range(self.n):
            M = [[*h[:c], self.K[r], *h[c + 1:]] for h, r in zip(Hs, rows)]
            N.append(_det(M))
        return lowest_terms(N, det)

    def _edges(self, HI: np.ndarray):
        """Edge directions at a vertex with active rows HI (extreme rays of H_I d <= 0)."""
        seen = set()
        for sub in itertools.combinations(range(len(HI)), self.n - 1):
            d = np.array(_cross(HI[list(sub)]), dtype=object)
            if not any(d):
                continue
            gI = HI.dot(d)
            if all(x <= 0 for x in gI):
                pass
            elif all(x >= 0 for x in gI):
                d = -d
            else:
                continue  # not an edge: the ray leaves C through another active row
            dk = _direction(d)
            if dk not in seen:
                seen.add(dk)
                yield d

    @staticmethod
    def _step(key, d, s_r, g_r) -> tuple[int, ...]:
        # v + t d with t = s_r / (den g_r): (g_r N + s_r d) / (g_r den).
        N, den = key[:-1], key[-1]
        return lowest_terms([g_r * N[c] + s_r * d[c] for c in range(len(d))], g_r * den)

    def neighbours(self, key) -> tuple[list, int]:
        """Vertices adjacent to ``key`` and the number of rows active there."""
        if not self.filtered:
            return self._neighbours_exact(key)
        x = np.array(_float(key))
        # Float slack per unit of d, and a bound on its error: rows above it are inactive.
        sf = self.Kf - self.Hf @ x
        sb = self.eps * (self.Kabs + self.Habs @ np.abs(x))
        near = np.flatnonzero(sf <= sb)
        s_near = self._slack_rows(key, near)
        act = near[s_near == 0]
        # Nearly active rows: their exact slack, rounded (int / int is correctly rounded).
        s_lo, s_hi = sf - sb, sf + sb
        for r, v in zip(near.tolist(), s_near.tolist()):
            v = v / key[-1]
            s_lo[r], s_hi[r] = v * (1 - 2.0 ** -51), v * (1 + 2.0 ** -51)
        out = []
        for d in self._edges(self.H[act]):
            df = d.astype(float)
            gf = self.Hf @ df
            gb = self.eps * (self.Habs @ np.abs(df))
            g_lo, g_hi = gf - gb, gf + gb
            positive = g_lo > 0
            unsure = np.flatnonzero(~positive & (g_hi >= 0))
            for r, v in zip(unsure.tolist(), self.H[unsure].dot(d).tolist()):
                v = float(v)
                positive[r] = v > 0
                g_lo[r], g_hi[r] = v * (1 - 2.0 ** -51), v * (1 + 2.0 ** -51)
            up = np.flatnonzero(positive)
            if len(up) == 0:
                raise GeometryError("the polyhedron is unbounded (an edge has no end)")
            # Bounds of the step t_r = s_r / g_r (s per unit of d), widened by 2^-50 for
            # the rounding of the bounds themselves.
            t_lo = s_lo[up] / g_hi[up] * (1 - 2.0 ** -50)
            t_hi = s_hi[up] / g_lo[up] * (1 + 2.0 ** -50)
            cand = up[t_lo <= np.min(t_hi)]
            s_c = self._slack_rows(key, cand)
            g_c = self.H[cand].dot(d)
            j = _argmin_ratio(s_c, g_c)
            out.append(self._step(key, d, s_c[j], g_c[j]))
        return out, len(act)

    def _neighbours_exact(self, key) -> tuple[list, int]:
        s = self.slack(key)
        act = np.flatnonzero(s == 0)
        out = []
        for d in self._edges(self.H[act]):
            g = self.H.dot(d)
            up = np.flatnonzero(g > 0)
            if len(up) == 0:
                raise GeometryError("the polyhedron is unbounded (an edge has no end)")
            r = up[_argmin_ratio(s[up], g[up])]
            out.append(self._step(key, d, s[r], g[r]))
        return out, len(act)

    def start(self, A: np.ndarray, b: np.ndarray) -> tuple[int, ...]:
        """One exact vertex, from a float LP optimum in a fixed generic direction."""
        n = self.n
        c = np.random.default_rng(20).standard_normal(n)  # fixed: the run is deterministic
        res = linprog(c, A_ub=A, b_ub=b, bounds=[(None, None)] * n, method="highs")
        if res.status == 2:
            raise GeometryError("the polyhedron is empty (its LP is infeasible)")
        if res.status == 3:
            raise GeometryError("the polyhedron is unbounded (its LP is unbounded)")
        if res.status != 0:
            raise GeometryError(f"no start vertex: the LP stopped with {res.message}")
        order = np.argsort(b - A @ res.x, kind="stable").tolist()
        done = 0
        for k in _START_WINDOWS:
            w = min(len(order), n + k)
            for pos in itertools.combinations(range(w), n):
                if pos[-1] < done:
                    continue  # tried in a smaller window
                key = self.solve([order[i] for i in pos])
                if key is not None and all(x >= 0 for x in self.slack(key)):
                    return key
            done = w
            if w == len(order):
                break
        raise GeometryError(f"no exact vertex among the {done} rows nearest the LP optimum "
                            "(the polyhedron is empty or flat in exact arithmetic)")


def _float(key) -> list[float]:
    return [x / key[-1] for x in key[:-1]]  # int / int is correctly rounded


def enumerate_vertices(A, b, name: str = "the polyhedron", *,
                       filtered: bool = True) -> VertexEnumeration:
    """Every vertex of the bounded polyhedron {x : A x <= b}, exactly.

    Parameters
    ----------
    A : (m, n) array
        Rows of the inequalities (any scaling; n >= 1).
    b : (m,) array
        Right-hand sides.
    name : str
        What the rows describe, for error messages (``A`` and ``b`` are named
        ``{name}.A`` and ``{name}.b``).
    filtered : bool
        Decide in floats, with a rigorous error bound, what the bound decides (the
        default; the result is the same, see :class:`_Rows`); False evaluates every row
        exactly at every pivot (slower by ~2x to ~10x).

    Returns
    -------
    VertexEnumeration

    Raises
    ------
    ValueError
        If ``A`` or ``b`` is not a finite array of matching shape.
    GeometryError
        If the polyhedron is empty, unbounded or has no vertex.

    Examples
    --------
    A square pyramid, whose apex is a vertex of four rows (a degenerate vertex):

    >>> A = [[0, 0, -1], [2, 0, 1], [-2, 0, 1], [0, 2, 1], [0, -2, 1]]
    >>> e = enumerate_vertices(A, [1, 1, 1, 1, 1])
    >>> len(e.exact), e.degenerate, e.max_active
    (5, 1, 4)
    """
    t0 = time.perf_counter()
    try:
        A = np.atleast_2d(np.asarray(A, dtype=float))
        b = np.asarray(b, dtype=float).reshape(-1)
    except (TypeError, ValueError) as err:
        raise ValueError(f"{name}.A and {name}.b must be arrays of numbers") from err
    if A.ndim != 2 or A.shape[1] < 1 or A.shape[0] != len(b):
        raise ValueError(f"{name}.A must be (m, n) with n >= 1 and {name}.b of length m; got "
                         f"{A.shape} and {b.shape}")
    for label, M in (("A", A), ("b", b)):
        if not np.all(np.isfinite(M)):
            bad = int(np.sum(~np.isfinite(M)))
            raise ValueError(f"{name}.{label} must be finite ({bad} entries are inf or nan)")
    if np.any(np.all(A == 0.0, axis=1)):
        raise ValueError(f"{name}.A has a zero row")
    if A.shape[1] == 1:  # an interval: its two ends, exactly
        return _interval(A[:, 0], b, t0)
    P = _Rows(A, b, filtered)
    start = P.start(A, b)
    found, todo = {start}, [start]
    degenerate, max_active = 0, 0
    while todo:
        nb, active = P.neighbours(todo.pop())
        degenerate += active > P.n
        max_active = max(max_active, active)
        for k in nb:
            if k not in found:
                found.add(k)
                todo.append(k)
    exact = sorted(found)
    V = np.array([_float(k) for k in exact], dtype=float).reshape(len(exact), P.n)
    return VertexEnumeration(exact, V, int(degenerate), int(max_active),
                             time.perf_counter() - t0)


def _interval(a: np.ndarray, b: np.ndarray, t0: float) -> VertexEnumeration:
    """The vertices of {x in R : a_i x <= b_i}: the largest lower and the smallest upper
    bound b_i / a_i, compared as exact fractions of the float data."""
    from fractions import Fraction

    bounds = [(Fraction(float(bi)) / Fraction(float(ai)), ai > 0) for ai, bi in zip(a, b)]
    upper = [f for f, up in bounds if up]
    lower = [f for f, up in bounds if not up]
    if not upper or not lower:
        raise GeometryError("the polyhedron is unbounded (an interval has no end)")
    lo, hi = max(lower), min(upper)
    if lo > hi:
        raise GeometryError("the polyhedron is empty (its bounds cross)")
    ends = sorted({lo, hi})
    active = [sum(f == e for f, _ in bounds) for e in ends]
    exact = [(e.numerator, e.denominator) for e in ends]
    V = np.array([[float(e)] for e in ends])
    return VertexEnumeration(exact, V, int(sum(k > 1 for k in active)), int(max(active)),
                             time.perf_counter() - t0)


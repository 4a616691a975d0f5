"""An exact rational recheck of the invariance certificate of C (Algorithm 2).

:func:`~softland.invariance.certify` proves C robust control invariant with float LPs
on float vertices. :func:`exact_certificate` redoes the proof in exact arithmetic from
the same data: every float (the rows H_C, K_C of C, the vertex systems (A_i, B_i), the
box D, the rows of U and X, the vertices of the error set W (9) and the certificate's
inputs u_j) is a dyadic rational m 2^e and is converted exactly; all arithmetic is then
on Python integers (numpy object arrays), and no decision depends on a tolerance.

1. Vertices. Each listed vertex x_j of C is matched to an exact vertex: among the rows
   active at x_j to within ``active`` (relative to the set's scale) three independent
   ones are solved exactly (Cramer's rule); the solution must satisfy every row of C
   exactly (its exactly active rows then have rank 3: it is a vertex). Of the feasible
   candidates the one nearest x_j is taken; distinct listed vertices must give
   distinct exact vertices.
2. Completeness. The exact vertex set is the closure of one exact vertex under
   adjacency pivots: at a vertex v with exactly active rows I (any number >= 3), the
   edge directions are the extreme rays of the tangent cone {d : H_I d <= 0}, i.e. the
   d = +-(h_p x h_q), p, q in I, with H_I d <= 0; an exact ratio test over the rows of
   C gives the neighbour (no bounding row: C is unbounded, fail). The graph of a
   polytope is connected, so the closure is vert(C); it must equal the matched set.
3. Invariance (12). For every exact vertex v with the input u of its listed vertex
   (an exact vertex no listed vertex matches gets the float vertex LP's input): u in U
   exactly, and for every kept vertex system i and every vertex w of W, row by row,

       H_C (A_i v + B_i u - B_i w) + |H_C| D <= K_C.

   The slack of a row is K_C - lhs with the rows of C as given (unit-norm up to
   rounding, as in :class:`~softland.invariance.InvarianceCertificate`). With ``X``,
   also C in X: X's rows hold exactly at every exact vertex.

Why the vertex checks suffice: for a realization (A, B) = sum_i lambda_i (A_i, B_i)
and x = sum_j mu_j v_j in C, take u(x) = sum_j mu_j u_j in U (U convex); for w in W =
conv{w_k}, w = sum_k nu_k w_k. The successor A x + B u(x) - B w is affine in each of
x (with u), w and lambda separately, so it equals sum_{i,j,k} lambda_i mu_j nu_k
(A_i v_j + B_i u_j - B_i w_k), a convex combination of the checked points; each lies in
C ⊖ [-D, D] = {z : H_C z + |H_C| D <= K_C}, which is convex, so the successor plus any
d in [-D, D] is in C. What is not rechecked: that D, derived in floating point by
:func:`~softland.invariance.reduce_cover`, bounds the dropped vertex systems, that the
cover (6) contains the plant, and that W contains the rounding errors (9). With
``cover``, every vertex system of the full cover is checked directly with D = 0
(``cover_holds``), which makes the first of these unnecessary.
"""

from __future__ import annotations

import dataclasses
import itertools
import time
from dataclasses import dataclass
from fractions import Fraction

import numpy as np

from softland.invariance import ReducedModel, vertex_lps
from softland.polyhedra import Polytope
from softland.systems import PolytopicSystem

# The point N / d in lowest terms (d > 0) as a hashable tuple: one normalization for
# both enumerations, so that their vertex sets compare key by key.
from softland.vertex_enumeration import lowest_terms

#: Rows within this residual (relative to max(1, |x|)) of a listed vertex are candidates
#: for its exact active set: only a search radius, every decision is exact.
ACTIVE = 1e-9


@dataclass(frozen=True, eq=False)
class ExactCertificate:
    """Result of the exact recheck of C's invariance certificate.

    One verdict, ``invariant``: C (its rows) is robust control invariant (12) by an
    exact proof: its exact vertex set is found, each vertex has an input in U exactly
    (the certificate's, pulled into U where the float LP overshot it, or the float LP's
    for a vertex the list misses) and every successor row has slack >= 0 (and C in X,
    if X is given); ``reason`` says why not (empty when it is). ``min_slack`` is the
    exact minimum slack rounded to a float (rows of C as given: unit-norm up to
    rounding, as for :class:`~softland.invariance.InvarianceCertificate`).

    Apart from the verdict, how the float certificate's own data compare with the exact
    ones (they do not enter the proof, which uses the exact vertices and moves inputs
    into U): ``listed_complete`` says whether the vertex list it was given is exactly
    C's vertex set (``unmatched_listed``, ``merged_listed``, ``missing_vertices`` count
    the differences), ``inputs_pulled_into_U`` how many of its inputs met U only to the
    LP's feasibility tolerance; ``notes`` says both in words.
    """

    invariant: bool
    min_slack: float
    vertices: int
    seconds: float
    listed_vertices: int = 0
    listed_complete: bool = False
    unmatched_listed: int = 0
    merged_listed: int = 0
    missing_vertices: int = 0
    inputs_pulled_into_U: int = 0
    systems: int = 0
    error_vertices: int = 0
    in_X: bool | None = None
    cover_holds: bool | None = None
    cover_min_slack: float | None = None
    cover_systems: int = 0
    reason: str = ""
    notes: str = ""

    def to_json(self) -> dict[str, object]:
        """The recheck's verdicts, counts and timing as JSON."""
        return dataclasses.asdict(self)


# -- exact dyadic arrays: M = I / 2**e with I an object array of Python ints ----------

def _dyadic(M) -> tuple[np.ndarray, int]:
    """(I, e) with M == I / 2**e exactly (one exponent for the whole array)."""
    M = np.asarray(M, dtype=float)
    if not np.all(np.isfinite(M)):
        raise ValueError("exact recheck needs finite data")
    pairs = [x.as_integer_ratio() for x in M.ravel().tolist()]
    e = max((q.bit_length() - 1 for _, q in pairs), default=0)
    ints = np.array([p << (e - (q.bit_length() - 1)) for p, q in pairs] or [0], dtype=object)
    return ints[:M.size].reshape(M.shape), e


def _common(*arrays: tuple[np.ndarray, int]) -> tuple[list[np.ndarray], int]:
    """Dyadic arrays brought to one exponent."""
    e = max(a[1] for a in arrays)
    return [a[0] * (1 << (e - a[1])) for a in arrays], e


def _float_point(key) -> np.ndarray:
    """The exact point ``key`` rounded to floats (correctly rounded division)."""
    return np.array([x / key[-1] for x in key[:-1]])


def _cramer(H: np.ndarray, b: np.ndarray):
    """Solution of the 3 x 3 integer system H x = b as (N, det), or None if singular."""
    det = _det3(H)
    if det == 0:
        return None
    N = []
    for c in range(3):
        Hc = H.copy()
        Hc[:, c] = b
        N.append(_det3(Hc))
    return N, det


def _det3(M) -> int:
    return (M[0, 0] * (M[1, 1] * M[2, 2] - M[1, 2] * M[2, 1])
            - M[0, 1] * (M[1, 0] * M[2, 2] - M[1, 2] * M[2, 0])
            + M[0, 2] * (M[1, 0] * M[2, 1] - M[1, 1] * M[2, 0]))


def _cross(a, b) -> np.ndarray:
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2],
                     a[0] * b[1] - a[1] * b[0]], dtype=object)


def _argmin_fraction(num: np.ndarray, den: np.ndarray) -> int:
    """Index of the exact minimum of num / den (den > 0), by correctly rounded floats.

    Python's int / int rounds correctly and rounding is monotone, so the exact minimum
    is among the entries whose float equals the smallest float; those are compared
    exactly.
    """
    f = np.array([int(n) / int(d) for n, d in zip(num, den)])
    ties = np.flatnonzero(f == f.min())
    best = int(ties[0])
    for k in ties[1:]:
        if num[k] * den[best] < num[best] * den[k]:
            best = int(k)
    return best


class _ExactPolytope:
    """The rows of C as integers, H x <= K with H = H_C 2^e, K = K_C 2^e."""

    def __init__(self, C: Polytope):
        if C.dim != 3:
            raise ValueError("the exact vertex enumeration is written for 3-D sets")
        (self.H, K), self.e = _common(_dyadic(C.A), _dyadic(C.b))
        self.K = K.reshape(-1)
        self.float_H, self.float_K = np.asarray(C.A, dtype=float), np.asarray(C.b, dtype=float)

    def slack(self, key) -> np.ndarray:
        """K d - H N at the point N / d (exact; sign = sign of K - H x)."""
        N, d = key[:3], key[3]
        return self.K * d - (self.H[:, 0] * N[0] + self.H[:, 1] * N[1] + self.H[:, 2] * N[2])

    def vertex_near(self, x: np.ndarray, active: float):
        """The exact vertex nearest the float point x, from its nearly active rows."""
        res = self.float_K - self.float_H @ x
        near = np.flatnonzero(res <= active * max(1.0, float(np.max(np.abs(x)))))
        near = near[np.argsort(res[near])][:10]
        best, dist = None, np.inf
        for rows in itertools.combinations(near.tolist(), 3):
            sol = _cramer(self.H[list(rows)], self.K[list(rows)])
            if sol is None:
                continue
            key = lowest_terms(*sol)
            if np.any(self.slack(key) < 0):
                continue
            dk = float(np.max(np.abs(_float_point(key) - x)))
            if dk < dist:
                best, dist = key, dk
        return best

    def neighbours(self, key) -> list[tuple[int, int, int, int]] | None:
        """Vertices adjacent to the vertex ``key``; None if an edge is unbounded."""
        s = self.slack(key)
        act = np.flatnonzero(s == 0)
        HI = self.H[act]
        out, seen = [], set()
        for p, q in itertools.combinations(range(len(act)), 2):
            d = _cross(HI[p], HI[q])
            if not any(d):
                continue
            g = HI @ d
            if all(x <= 0 for x in g):
                pass
            elif all(x >= 0 for x in g):
                d = -d
            else:
                continue  # a 2-D face's normal direction cuts into the tangent cone
            dk = lowest_terms(d, 1)[:3]
            if dk in seen:
                continue
            seen.add(dk)
            g = self.H @ d
            up = np.flatnonzero(g > 0)
            if len(up) == 0:
                return None
            r = up[_argmin_fraction(s[up], g[up])]
            N, den = key[:3], key[3]
            # v + t d with t = s_r / (den g_r): (g_r N + s_r d) / (g_r den).
            out.append(lowest_terms([g[r] * N[c] + s[r] * d[c] for c in range(3)], g[r] * den))
        return out


def _closure(P: _ExactPolytope, start):
    """All vertices reachable from ``start`` by adjacency pivots (None: unbounded)."""
    found, todo = {start}, [start]
    while todo:
        nb = P.neighbours(todo.pop())
        if nb is None:
            return None
        for k in nb:
            if k not in found:
                found.add(k)
                todo.append(k)
    return found


def _float_inputs(C: Polytope, model: ReducedModel, U: Polytope, W: Polytope | None,
                  V: np.ndarray) -> np.ndarray:
    """The inputs of the float vertex LPs of :func:`~softland.invariance.certify` at V."""
    return vertex_lps(C, V, model, U, W)[1]


def _pull_into_U(u: np.ndarray, UA: np.ndarray, Ub: np.ndarray,
                 centre: np.ndarray) -> np.ndarray | None:
    """u moved towards ``centre`` by the least 2^-k until U.A u <= U.b holds exactly.

    The float LP meets U only to its feasibility tolerance; a float u' = c + (1 - 2^-k)
    (u - c), k = 52, 51, ..., is taken as soon as it lies in U exactly (checked on the
    float u' itself, so the rounding of u' does not matter). None if no k <= 52 works.
    """
    for k in range(52, 0, -1):
        v = centre + (1.0 - 2.0 ** -k) * (u - centre)
        Vd, ev = _dyadic(v)
        if np.all(UA @ Vd <= Ub * (1 << ev)):
            return v
    return None


def _numerators_denominators(keys: list) -> tuple[np.ndarray, np.ndarray]:
    """The exact points N / d of ``keys`` as a 3 x len(keys) array of N and the d's."""
    Nm = np.array([k[:3] for k in keys], dtype=object).T
    dv = np.array([k[3] for k in keys], dtype=object)
    return Nm, dv


def _invariance_slack(P: _ExactPolytope, keys: list, Ud: tuple[np.ndarray, int],
                      systems: PolytopicSystem, D, Wv: np.ndarray | None):
    """Exact min over vertices, systems, rows of K_C - H_C(A_i v + B_i u) - h_W - |H_C| D.

    Returns (min slack as a Fraction, all slacks >= 0). ``Ud`` holds the inputs, one
    column per vertex, as a dyadic array.
    """
    Nm, dv = _numerators_denominators(keys)
    U_int, c = Ud
    H, K, e = P.H, P.K, P.e
    absH = np.abs(H)
    D_int, eD = _dyadic(D)
    hD = absH @ D_int  # |H_C| D 2^(e + eD)
    best, ok = None, True
    for A, B in zip(systems.A, systems.B):
        A_int, a = _dyadic(A)
        B_int, bb = _dyadic(B)
        HB = H @ B_int  # H_C B_i 2^(e + bb)
        if Wv is None:
            hW, ew = np.zeros(len(K), dtype=object), 0
        else:
            W_int, ew = _dyadic(Wv)
            hW = np.max(-(HB @ W_int.T), axis=1)  # max_w -H_C B_i w, 2^(e + bb + ew)
        # R0 = K_C - h_W - |H_C| D as R0_int / 2^F.
        (Kx, hWx, hDx), F = _common((K, e), (hW, e + bb + ew), (hD, e + eD))
        R0 = Kx - hWx - hDx
        # z = A_i v + B_i u = z_num / z_den, z_den = den 2^(a + bb + c).
        z_num = (A_int @ Nm) * (1 << (bb + c)) + (B_int @ U_int) * (dv * (1 << a))[None, :]
        z_den = dv * (1 << (a + bb + c))
        # slack 2^(F + e) z_den = R0_int 2^e z_den - H_int z_num 2^F (positive scale).
        T = R0[:, None] * (z_den * (1 << e))[None, :] - H @ (z_num * (1 << F))
        if np.any(T < 0):
            ok = False
        rows = np.argmin(T, axis=0)
        cols = np.arange(len(keys))
        scale = z_den * (1 << (F + e))
        j = _argmin_fraction(T[rows, cols], scale)
        val = Fraction(int(T[rows[j], j]), int(scale[j]))
        best = val if best is None or val < best else best
    return best, ok


def _share_float_images(listed: np.ndarray, match: list, missing: set):
    """Give each repeated listed point to a missing exact vertex with the same float image.

    A listed point is the float of an exact vertex; two listed points that match one exact
    vertex while another exact vertex rounds to the same floats (to 8 ulp) are the floats
    of both. Returns the new match, how many listed points still merge, the missing set.
    """
    match, missing = list(match), set(missing)
    images = {k: _float_point(k) for k in missing}
    seen = set()
    for i, k in enumerate(match):
        if k is None:
            continue
        if k not in seen:
            seen.add(k)
            continue
        x = listed[i]
        eps = 8 * np.finfo(float).eps * max(1.0, float(np.max(np.abs(x))))
        same = [j for j in sorted(missing) if np.max(np.abs(images[j] - x)) <= eps]
        if same:
            match[i] = same[0]
            missing.discard(same[0])
            seen.add(same[0])
    matched = [k for k in match if k is not None]
    return match, len(matched) - len(set(matched)), missing


def _checked_inputs(inputs, count: int, m: int) -> np.ndarray:
    """The certificate's inputs u_j as a finite (count, m) float array (else ValueError)."""
    try:
        inputs = np.asarray(inputs, dtype=float)
    except (TypeError, ValueError) as err:
        raise ValueError(f"inputs must be an array of numbers, got {inputs!r}") from err
    if inputs.shape != (count, m):
        raise ValueError(f"inputs must have shape ({count}, {m}) (one input per "
                         f"listed vertex of C), got {inputs.shape}")
    if not np.isfinite(inputs).all():
        raise ValueError("inputs must be finite (a vertex without an input has no "
                         "certificate to recheck)")
    return inputs


def _unmatched_and_merged(match: list) -> tuple[int, int]:
    """Step 1's tally: listed vertices with no exact vertex, and repeats of a matched one."""
    unmatched = sum(k is None for k in match)
    matched = [k for k in match if k is not None]
    return unmatched, len(matched) - len(set(matched))


def _listing_notes(unmatched: int, merged: int) -> list[str]:
    """Step 1's differences between the listed and the exact vertices, in words."""
    notes = []
    if unmatched:
        notes.append(f"{unmatched} listed vertices match no exact vertex")
    if merged:
        notes.append(f"{merged} listed vertices merge into others")
    return notes


def _pair_with_closure(listed: np.ndarray, match: list, merged: int, exact: set):
    """Step 2's comparison of the matched vertices with vert(C) (the closure ``exact``).

    Returns the match (repeated listed points shared among exact vertices of one float
    image, :func:`_share_float_images`), how many listed points still merge, and the
    exact vertices no listed point matches.
    """
    missing = exact - {k for k in match if k is not None}
    if merged and missing:
        # Distinct exact vertices closer than a float's rounding (C can have edges of
        # ~1e-16, between nearly coincident rows) have one float image: each of its
        # listed copies stands for one of them, as the float enumeration listed them.
        match, merged, missing = _share_float_images(listed, match, missing)
    return match, merged, missing


def _vertex_inputs(C: Polytope, model: ReducedModel, U: Polytope, W: Polytope | None,
                   keys: list, match: list, inputs: np.ndarray) -> np.ndarray:
    """Step 3's input per exact vertex: its listed vertex's u_j, else the float vertex LP's.

    Row j is for ``keys[j]``; of several listed vertices matching one exact vertex the
    first gives its input; NaN where the float LP has none.
    """
    by_key = {}
    for k, u in zip(match, inputs):
        if k is not None and k not in by_key:
            by_key[k] = u
    U_in = np.full((len(keys), inputs.shape[1]), np.nan)
    lost = [j for j, k in enumerate(keys) if k not in by_key]
    for j, k in enumerate(keys):
        if k in by_key:
            U_in[j] = by_key[k]
    if lost:
        U_in[lost] = _float_inputs(C, model, U, W, np.array([_float_point(keys[j])
                                                               for j in lost]))
    return U_in


def _inputs_into_U(U_in: np.ndarray, U: Polytope) -> tuple[int, int]:
    """Step 3's u in U exactly: each row of ``U_in`` kept, pulled into U or set to U's centre.

    In place: an input outside U is pulled into it (:func:`_pull_into_U`); one that is
    not finite or cannot be pulled becomes the centre of U's vertices. Returns (inputs
    pulled into U, vertices left without an input in U).
    """
    (UA, Ub), _ = _common(_dyadic(U.A), _dyadic(U.b))
    centre = np.mean(np.asarray(U.vertices, dtype=float), axis=0)
    pulled, no_input = 0, 0
    for j in range(len(U_in)):
        u = U_in[j]
        if not np.all(np.isfinite(u)):
            no_input += 1
            U_in[j] = centre
            continue
        Vd, ev = _dyadic(u)
        if np.all(UA @ Vd <= Ub * (1 << ev)):
            continue
        pulled += 1
        v = _pull_into_U(u, UA, Ub, centre)
        if v is None:
            no_input += 1
            U_in[j] = centre
        else:
            U_in[j] = v
    return pulled, no_input


def _vertices_in(X: Polytope, keys: list) -> bool:
    """Whether every exact vertex N / d satisfies X's rows exactly (X.A N <= X.b d)."""
    (XA, Xb), _ = _common(_dyadic(X.A), _dyadic(X.b))
    Nm, dv = _numerators_denominators(keys)
    return bool(np.all(XA @ Nm <= Xb.reshape(-1, 1) * dv[None, :]))


def exact_certificate(C: Polytope, model: ReducedModel, U: Polytope, W: Polytope | None,
                      inputs: np.ndarray, X: Polytope | None = None,
                      cover: PolytopicSystem | None = None,
                      active: float = ACTIVE) -> ExactCertificate:
    """Recheck in exact rational arithmetic that C is robust control invariant (12).

    Parameters
    ----------
    C : Polytope
        The 3-D set: its rows (``C.A x <= C.b``) and the vertex list the float
        certificate checked (``C.vertices``: ``Polytope(C.A, C.b, cert.points)`` for a
        certificate ``cert`` of :func:`~softland.invariance.certify`).
    model : ReducedModel
        The kept vertex systems and the additive box D, as given to ``certify``.
    U : Polytope
        The relaxed input set (its rows are used).
    W : Polytope or None
        The error set (9) (its vertices are used); None for no rounding.
    inputs : (len(C.vertices), m) array
        The certificate's input per listed vertex (``InvarianceCertificate.inputs``).
    X : Polytope, optional
        Rows that every vertex of C must satisfy exactly (``in_X``).
    cover : PolytopicSystem, optional
        The full cover (6), checked directly with D = 0 (``cover_holds``).
    active : float
        Search radius for a listed vertex's active rows (see ``ACTIVE``).

    Returns
    -------
    ExactCertificate

    Raises
    ------
    ValueError
        If ``inputs`` is not a finite (len(C.vertices), m) array.
    """
    t0 = time.perf_counter()
    P = _ExactPolytope(C)
    listed = np.asarray(C.vertices, dtype=float)
    inputs = _checked_inputs(inputs, len(listed), U.dim)
    # 1. Vertices: the exact vertex nearest each listed one.
    match = [P.vertex_near(x, active) for x in listed]
    unmatched, merged = _unmatched_and_merged(match)
    # 2. Completeness: vert(C) is the closure of one exact vertex under adjacency pivots.
    matched = [k for k in match if k is not None]
    exact = _closure(P, matched[0]) if matched else None
    if exact is None:
        return ExactCertificate(False, -np.inf, 0, time.perf_counter() - t0, len(listed),
                                False, unmatched, merged,
                                reason="no vertex matched or C is unbounded",
                                notes="; ".join(_listing_notes(unmatched, merged)))
    match, merged, missing = _pair_with_closure(listed, match, merged, exact)
    # Impossible for exact vertices (each is in the closure); kept as a guard.
    stray = {k for k in match if k is not None} - exact
    reasons = _listing_notes(unmatched, merged)
    if missing:
        reasons.append(f"{len(missing)} exact vertices are not listed")
    # 3. Invariance (12): an input in U exactly per exact vertex, then every successor.
    keys = sorted(exact)
    U_in = _vertex_inputs(C, model, U, W, keys, match, inputs)
    pulled, no_input = _inputs_into_U(U_in, U)
    if pulled:
        reasons.append(f"{pulled} inputs are outside U (pulled into U)")
    proof = []
    if stray:
        proof.append(f"{len(stray)} matched points are outside the closure")
    if no_input:
        proof.append(f"{no_input} vertices have no input in U")
    Ud = _dyadic(U_in.T)
    Wv = None if W is None else np.asarray(W.vertices, dtype=float)
    low, ok = _invariance_slack(P, keys, Ud, model.systems, model.D, Wv)
    if not ok:
        proof.append("some successor leaves C")
    in_X = None
    if X is not None:
        in_X = _vertices_in(X, keys)
        if not in_X:
            proof.append("C is not inside X")
    cover_holds = cover_low = None
    if cover is not None:
        c_low, c_ok = _invariance_slack(P, keys, Ud, cover, np.zeros(C.dim), Wv)
        cover_holds, cover_low = bool(c_ok and not no_input), float(c_low)
    return ExactCertificate(
        invariant=not proof, min_slack=float(low), vertices=len(exact),
        seconds=time.perf_counter() - t0, listed_vertices=len(listed),
        listed_complete=not (unmatched or merged or missing or stray),
        unmatched_listed=unmatched, merged_listed=merged, missing_vertices=len(missing),
        inputs_pulled_into_U=pulled, systems=len(model.systems),
        error_vertices=0 if Wv is None else len(Wv), in_X=in_X, cover_holds=cover_holds,
        cover_min_slack=cover_low, cover_systems=0 if cover is None else len(cover),
        reason="; ".join(proof), notes="; ".join(reasons))

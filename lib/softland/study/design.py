"""The offline design pipeline of the case study and its export to ``design.json``.

Runs, in order: the polytopic cover (6), Algorithm 1 with problem (10) and the error
set (9), Algorithm 2 with its certificate, the certificate's exact rational recheck
(:mod:`softland.exact`) and the admissible set C_xu (13); writes
everything a reader (or a later stage) needs into one JSON file
whose H-representations are ``{"A": [[...]], "b": [...]}`` meaning ``A x <= b``.

The file doubles as the cache of the design: it carries ``input_hash``, a hash of
the case-study parameters, the tolerances and the package version, and is reused
when the hash matches. ``python -m softland.study design --force`` rebuilds it.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import logging
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from softland import __version__, tolerances
from softland.exact import ExactCertificate, exact_certificate
from softland.invariance import RCISet, ReducedModel, admissible_set, algorithm2, reduce_cover
from softland.polyhedra import Polytope
from softland.relaxed_input import RelaxedInputSet, algorithm1
from softland.rounding import RoundingRule
from softland.study import paths, provenance
from softland.study.case_study import CaseStudy, ledger
from softland.study.readings import READINGS
from softland.study.vehicle import RATIO_BOX_CORNERS, nominal_model, polytopic_cover, ratio_box
from softland.systems import PolytopicSystem
from softland.tolerances import DEFAULT, Tolerances

log = logging.getLogger(__name__)

DEFAULT_PATH = paths.DESIGN


#: Imported by the design for the file's metadata only (documentation, no computation).
NOT_CODE = ("softland.study.readings",)


def input_hash(case: CaseStudy, tol: Tolerances) -> str:
    """Hash of everything the design depends on: the offline parameters and tolerances
    (values) and the code that computes it (:func:`softland.study.provenance.code_version`
    of this module and its imports, prose left out)."""
    return provenance.digest({
        "case": case.parameters("offline"), "tol": tolerances.offline(tol),
        "code": provenance.code_version([__name__], exclude=NOT_CODE)})[:16]


def _jsonable(rows: list[dict[str, object]]) -> list[dict[str, object]]:
    """Ledger rows as JSON reads them back (tuples become lists)."""
    return json.loads(json.dumps(rows))


@dataclass(frozen=True, eq=False)
class Design:
    """The offline design of one case study: W*, U, the error set, C and C_xu, as arrays.

    One type whether the design was just computed (:func:`compute_design`) or read back
    from ``design.json`` (:meth:`from_json`). The live results of the offline run
    (``algorithm1`` with its per-iteration designs, ``rci`` with its certificate) exist
    only after a computation; read from JSON they are None, and their JSON summaries are
    in :attr:`raw`.
    """

    raw: dict
    Q: np.ndarray
    W_star: np.ndarray
    P_star: np.ndarray
    F_star: np.ndarray
    U: Polytope
    X: Polytope
    error_set: Polytope
    systems: PolytopicSystem
    reduced: ReducedModel
    C: Polytope
    X_rci: Polytope
    C_xu: Polytope
    nominal: tuple[np.ndarray, np.ndarray]
    algorithm1: RelaxedInputSet | None = None
    rci: RCISet | None = None

    @property
    def rule(self) -> RoundingRule:
        """The rounding rule (7) with the designed weight W*."""
        return RoundingRule(self.Q, self.W_star)

    @property
    def exact_certificate(self) -> dict[str, object] | None:
        """The exact rational recheck of C's certificate (:mod:`softland.exact`) as JSON."""
        return self.raw.get("exact_certificate")

    @property
    def seconds(self) -> dict[str, float]:
        """Wall time of each offline stage."""
        return self.raw["seconds"]

    def to_json(self) -> dict[str, object]:
        """Everything a reader or a later stage needs, as JSON (the ``design.json`` schema)."""
        return self.raw

    @classmethod
    def from_json(cls, raw: dict, *, algorithm1: RelaxedInputSet | None = None,
                  rci: RCISet | None = None) -> Design:
        """A :class:`Design` from the ``design.json`` dictionary."""
        arr = np.asarray

        def poly(key: str) -> Polytope:
            P = raw[key]
            return Polytope(arr(P["A"]), arr(P["b"]),
                            arr(P["vertices"]) if "vertices" in P else None)

        systems = PolytopicSystem(arr([s["A"] for s in raw["vertex_systems"]]),
                                  arr([s["B"] for s in raw["vertex_systems"]]))
        pre = raw["pre_model"]
        kept = arr(pre["kept_vertex_systems"], dtype=int)
        reduced = ReducedModel(PolytopicSystem(systems.A[kept], systems.B[kept]),
                               arr(pre["D"]), float(pre["max_residual"]))
        nominal = (arr(raw["nominal_system"]["A"]), arr(raw["nominal_system"]["B"]))
        return cls(raw, arr(raw["Q"]), arr(raw["W_star"]), arr(raw["P_star"]),
                   arr(raw["F_star"]), poly("U"), poly("X"), poly("error_set"), systems,
                   reduced, poly("C"), poly("X_rci"), poly("C_xu"), nominal, algorithm1, rci)


def _export(case: CaseStudy, tol: Tolerances, systems: PolytopicSystem,
            nominal: tuple[np.ndarray, np.ndarray], alg1: RelaxedInputSet,
            reduced: ReducedModel, rci: RCISet, exact: ExactCertificate | None, C_xu: Polytope,
            seconds: dict[str, float]) -> dict[str, object]:
    """The ``design.json`` dictionary of a computed design."""
    d = alg1.design
    A_nom, B_nom = nominal
    return {
        "softland_version": __version__,
        "input_hash": input_hash(case, tol),
        "parameters": case.parameters(),
        "units": case.units,
        "ledger": ledger(case),
        "readings": list(READINGS),
        "tolerances": _jsonable(tolerances.ledger(tol)),
        "ratio_box": ratio_box(case),
        "dt": case.dt,
        "state": ["y [m]", "y' [m/s]", "x_q [kN-equivalent command]"],
        "input": ["q_e", "q_a"],
        "Q": case.Q.tolist(),
        "nominal_system": {"A": A_nom.tolist(), "B": B_nom.tolist()},
        "vertex_systems": systems.to_json(),
        "X": {"A": case.X.A.tolist(), "b": case.X.b.tolist()},
        "U": alg1.U.to_json(),
        "W_star": d.W.tolist(),
        "P_star": d.P.tolist(),
        "F_star": d.F.tolist(),
        "alpha": d.alpha,
        "logdet_Y": d.logdet_Y,
        "sdp_certificate": d.certificate.to_json(),
        "error_set_vertices": alg1.error_set.vertices.tolist(),
        "error_set": alg1.error_set.to_json(),
        "max_wWw": alg1.chosen.max_wWw,
        "algorithm1": [it.to_json() for it in alg1.history],
        "algorithm1_chosen_k": alg1.chosen.k,
        "algorithm1_stop_reason": alg1.stop_reason,
        "X_rci": rci.X_rci.to_json(),
        "pre_model": {**reduced.to_json(), "kept_vertex_systems":
                      [int(i) for i in RATIO_BOX_CORNERS]},
        "C": rci.C.to_json(),
        # H-representation only: its vertices (thousands, in R^5) are not needed.
        "C_xu": {"A": C_xu.A.tolist(), "b": C_xu.b.tolist()},
        "algorithm2": rci.to_json(),
        "exact_certificate": exact.to_json() if exact is not None else None,
        "seconds": seconds,
    }


def relaxed_input_set(case: CaseStudy, systems: PolytopicSystem,
                      tol: Tolerances = DEFAULT, call=None) -> RelaxedInputSet:
    """Algorithm 1 with the returned U chosen as ``case.relaxed_input`` says.

    'last_passing': the last U_k whose error set lies in E(W_k*) (what
    :func:`~softland.relaxed_input.algorithm1` returns); 'conv_q': U_0 = conv(Q) (one
    iteration); 'first_failing': the paper's literal reading of 'until W_k not in
    E(W_k*); U = U_k', the first U_k that fails. If Algorithm 1 stopped for another
    reason (a fixed point, the iteration cap, an infeasible SDP), no U_k failed and the
    last passing one is returned; ``stop_reason`` says which. ``call(fn, *args)`` runs
    Algorithm 1 (default: directly; :func:`compute_design` passes the cache).
    """
    call = _direct if call is None else call
    if case.relaxed_input == "conv_q":
        return call(algorithm1, case.Q, systems, case.X,
                    dataclasses.replace(tol, max_algorithm1_iterations=1))
    alg1 = call(algorithm1, case.Q, systems, case.X, tol)
    last = alg1.history[-1]
    if case.relaxed_input == "first_failing" and not last.contained:
        return dataclasses.replace(alg1, chosen=last)
    return alg1


def _direct(fn, *args, **kwargs):
    return fn(*args, **kwargs)


def compute_design(case: CaseStudy | None = None, tol: Tolerances = DEFAULT,
                   cache: bool = False, exact: bool = False) -> Design:
    """Run the offline design of a case study: cover (6), Algorithm 1, Algorithm 2, C_xu (13).

    C's certificate (``raw["algorithm2"]["certificate"]``) checks every vertex of C's
    rows, found by an exact enumeration (its ``vertex_enumeration``), and states apart
    how Qhull's list compares (its ``listed_vertices``). With ``exact`` the certificate
    is also rechecked in exact rational arithmetic
    (:func:`softland.exact.exact_certificate`, ~25 s on the baseline: done for the designs
    written to ``design.json``, not for the atlas's or the benchmark's).

    With ``cache`` every stage goes through :func:`softland.study.cache.cached` with the
    arguments the notebooks pass, so the figures pipeline and the notebooks compute a
    design once between them; ``seconds`` then says which stages were loaded
    (``from_cache``), whose times are load times.
    """
    case = CaseStudy() if case is None else case
    if cache:
        from softland.study.cache import cached, is_cached

        hits = []

        def call(fn, *args, **kwargs):  # the cached call, noting which stages were loaded
            if is_cached(fn, *args, **kwargs):
                hits.append(fn.__name__)
            return cached(fn, *args, **kwargs)
    else:
        call, hits = _direct, []
    t0 = time.perf_counter()
    systems = call(polytopic_cover, case, tol)
    t1 = time.perf_counter()
    alg1 = relaxed_input_set(case, systems, tol, call)
    t2 = time.perf_counter()
    X_rci = case.X_rci
    reduced = reduce_cover(systems, RATIO_BOX_CORNERS, X_rci, Polytope.from_vertices(case.Q))
    rci = call(algorithm2, reduced, X_rci, alg1.U, alg1.error_set, tol,
               max_iterations=case.rci_iterations, dt=case.dt)
    t3 = time.perf_counter()
    recheck = None
    if exact:
        # The vertices the float certificate checked (its exact enumeration), not Qhull's.
        checked = Polytope(rci.C.A, rci.C.b, rci.certificate.points)
        recheck = call(exact_certificate, checked, reduced, alg1.U, alg1.error_set,
                       rci.certificate.inputs, X_rci)
        log.info("exact recheck of C: invariant %s%s; %d exact vertices, certificate's list "
                 "complete %s (%s), %.1f s", recheck.invariant,
                 f" ({recheck.reason})" if recheck.reason else "", recheck.vertices,
                 recheck.listed_complete, recheck.notes or "no differences", recheck.seconds)
    t3x = time.perf_counter()
    C_xu = call(admissible_set, rci.C, reduced, alg1.U, alg1.error_set, tol)
    t4 = time.perf_counter()
    seconds = {"cover_s": t1 - t0, "algorithm1_s": t2 - t1,
               "algorithm2_s": t3 - t2 - rci.certificate.seconds,
               "certificate_s": rci.certificate.seconds,
               "exact_certificate_s": t3x - t3,
               "admissible_set_s": t4 - t3x, "total_s": t4 - t0}
    if hits:
        seconds["from_cache"] = hits
    raw = _export(case, tol, systems, nominal_model(case), alg1, reduced, rci, recheck, C_xu,
                  seconds)
    # Through JSON and back: a computed design and a loaded one hold the same values.
    return Design.from_json(json.loads(json.dumps(raw)), algorithm1=alg1, rci=rci)


def write_design(path: Path = DEFAULT_PATH, case: CaseStudy | None = None,
                 tol: Tolerances = DEFAULT, force: bool = False) -> dict[str, object]:
    """Compute the design and write it to ``path``, unless a file with the same hash exists."""
    case = CaseStudy() if case is None else case
    path = Path(path)
    if not force and path.exists():
        old = json.loads(path.read_text())
        # A design.json from before the exact recheck (softland.exact) is recomputed.
        if old.get("input_hash") == input_hash(case, tol) and "exact_certificate" in old:
            log.info("design cache hit: %s (hash %s)", path, old["input_hash"])
            # Only the offline values are inputs (the hash); the rest of the parameters, the
            # ledgers and the readings are documentation: keep them current.
            docs = {"parameters": _jsonable([case.parameters()])[0], "units": case.units,
                    "ledger": _jsonable(ledger(case)), "readings": list(READINGS),
                    "tolerances": _jsonable(tolerances.ledger(tol))}
            if any(old.get(k) != v for k, v in docs.items()):
                old.update(docs)
                path.write_text(json.dumps(old, indent=1) + "\n")
            return old
    data = compute_design(case, tol, cache=True, exact=True).to_json()
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(data, indent=1) + "\n")
    log.info("wrote %s in %.1f s", path, data["seconds"]["total_s"])
    return data


def load_design(path: Path = DEFAULT_PATH) -> Design:
    """Read ``design.json`` into a :class:`Design`."""
    return Design.from_json(json.loads(Path(path).read_text()))


def design_for(case: CaseStudy | None = None, tol: Tolerances = DEFAULT,
               path: Path = DEFAULT_PATH, force: bool = False) -> Design:
    """The design of ``case``: read from ``path`` when its input hash matches, else computed
    and written there (the cache of every later stage, the notebooks included)."""
    return Design.from_json(write_design(path, case, tol, force))


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The ``design`` command's options (:mod:`softland.study.cli`)."""
    parser.add_argument("--out", type=Path, default=DEFAULT_PATH)
    parser.add_argument("--force", action="store_true", help="recompute even on a cache hit")


def command(args: argparse.Namespace) -> None:
    """Write the design of the baseline case (cached by input hash) and print its summary."""
    logging.basicConfig(level=logging.INFO, format="%(name)s: %(message)s")
    data = write_design(args.out, force=args.force)
    a2 = data["algorithm2"]
    print(f"W* = {np.array(data['W_star']).round(4).tolist()}, alpha* = {data['alpha']:.4f}, "
          f"Algorithm 1 chose k = {data['algorithm1_chosen_k']} "
          f"({data['algorithm1_stop_reason']}); C: {a2['iterations']} iterations, "
          f"{a2['facets']} facets, {a2['vertices']} vertices, certificate slack "
          f"{a2['certificate']['min_slack']:.2e}; {data['seconds']['total_s']:.1f} s")

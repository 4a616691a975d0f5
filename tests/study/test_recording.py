"""The rerun recording and its dashboard blueprint, read back from the .rrd file."""

from __future__ import annotations

from pathlib import Path
from typing import NamedTuple

import numpy as np
import pytest

from softland.polyhedra import polygon
from softland.study.montecarlo import run
from softland.study.recording import APPLICATION_ID, TIMELINE, VELOCITY_SCALE, write_recording
from softland.study.vehicle import phase_plane


# -- readers of an .rrd file: rerun's chunk API, for these tests only ---------------------
def _chunks(path: Path, kind: str):
    """The chunks of the first store of ``kind`` ('recording' or 'blueprint') in a file."""
    from rerun.chunk import RrdReader

    reader = RrdReader(str(path))
    stores = reader.recordings() if kind == "recording" else reader.blueprints()
    if not stores:
        raise ValueError(f"{path} holds no {kind} store")
    return stores[0], reader.stream(store=stores[0]).to_chunks()


class Series(NamedTuple):
    """One scalar series read back: ``step`` k, ``time`` in seconds, ``values``.

    ``values`` is an array for a series of one instance, else a list (one row per
    sample) of arrays of instances.
    """

    step: np.ndarray
    time: np.ndarray
    values: np.ndarray | list[np.ndarray]


def read_series(path: Path) -> dict[str, Series]:
    """Read the scalar series of a recording back: entity path -> series ordered by step."""
    out: dict[str, list[tuple[int, int, list[float]]]] = {}
    for chunk in _chunks(path, "recording")[1]:
        if chunk.is_static or "step" not in chunk.timeline_names:
            continue
        batch = chunk.to_record_batch()
        if "Scalars:scalars" not in batch.schema.names:
            continue
        steps = batch.column("step").to_pylist()
        ns = batch.column(TIMELINE).cast("int64").to_pylist()  # durations are stored in ns
        rows = batch.column("Scalars:scalars").to_pylist()
        out.setdefault(chunk.entity_path.lstrip("/"), []).extend(zip(steps, ns, rows))
    series = {}
    for entity, rows in out.items():
        rows.sort(key=lambda r: r[0])
        k, ns = np.array([r[0] for r in rows]), np.array([r[1] for r in rows])
        values = [np.array(r[2], dtype=float) for r in rows]
        single = all(len(v) == 1 for v in values)
        series[entity] = Series(k, ns * 1e-9, np.concatenate(values) if single else values)
    return series


def read_static(path: Path, entity: str, component: str) -> list:
    """The static values of ``component`` (e.g. ``"LineStrips2D:strips"``) of an entity."""
    for chunk in _chunks(path, "recording")[1]:
        if chunk.is_static and chunk.entity_path.lstrip("/") == entity:
            batch = chunk.to_record_batch()
            if component in batch.schema.names:
                return batch.column(component).to_pylist()[-1]
    raise KeyError(f"{entity} has no static {component}")


_KINDS = {1: "tabs", 2: "horizontal", 3: "vertical", 4: "grid"}


def read_blueprint(path: Path) -> dict:
    """Read the blueprint stored in an .rrd file back as a tree of plain dicts.

    Returns
    -------
    dict
        ``application_id`` of the blueprint store, ``root`` (containers as ``{"kind",
        "name", "shares", "children"}``, views as ``{"class", "name", "origin",
        "contents", "properties"}``) and ``panels`` (panel name -> its fields, e.g. the
        time panel's ``timeline``). Fields are rerun's component columns without the
        archetype prefix.
    """
    store, chunks = _chunks(path, "blueprint")
    fields: dict[str, dict[str, object]] = {}
    for chunk in chunks:
        batch = chunk.to_record_batch()
        entry = fields.setdefault(chunk.entity_path.lstrip("/"), {})
        for name in batch.schema.names:
            if ":" in name:  # component columns are "Archetype:field"
                entry[name.split(":", 1)[1]] = batch.column(name).to_pylist()[-1]

    def node(key: str) -> dict:
        f = fields[key]
        if key.startswith("container/"):
            return {"kind": _KINDS[f["container_kind"][0]],
                    "name": (f.get("display_name") or [None])[0],
                    "shares": f.get("col_shares") or f.get("row_shares"),
                    "children": [node(c) for c in f.get("contents") or []]}
        props = {k.removeprefix(f"{key}/"): v for k, v in fields.items()
                 if k.startswith(f"{key}/") and k != f"{key}/ViewContents"}
        return {"class": f["class_identifier"][0], "name": (f.get("display_name") or [None])[0],
                "origin": f["space_origin"][0],
                "contents": fields.get(f"{key}/ViewContents", {}).get("query"),
                "properties": props}

    import uuid

    root = fields["viewport"]["root_container"][0]
    return {"application_id": store.application_id,
            "root": node(f"container/{uuid.UUID(bytes=bytes(root))}"),
            "panels": {k: v for k, v in fields.items() if k.endswith("_panel")}}


# Not the ledger's trial: the recording must show the trial it is given.
SELECTED = ("naive", "fast", 2)


@pytest.fixture(scope="module")
def runs(design, case):
    return run(design, case, trials=3)


@pytest.fixture(scope="module")
def rrd(design, runs, tmp_path_factory):
    path = tmp_path_factory.mktemp("rec") / "cl.rrd"
    write_recording(path, runs, *phase_plane(design.X_rci, design.C), selected=SELECTED)
    return path


def views(node: dict) -> list[dict]:
    """The views of a blueprint tree, depth first."""
    if "class" in node:
        return [node]
    return [v for child in node["children"] for v in views(child)]


def selects(query: str, entity: str) -> bool:
    """Whether a view-contents expression of the form '/a/b/**' selects ``entity``."""
    assert query.endswith("/**"), query  # the only form the dashboard uses
    prefix = query.removesuffix("/**").lstrip("/")
    return entity == prefix or entity.startswith(prefix + "/")


def test_blueprint_is_in_the_file(rrd):
    from rerun.chunk import RrdReader

    reader = RrdReader(str(rrd))
    (recording,) = reader.recordings()
    bp = read_blueprint(rrd)
    # The viewer applies a blueprint to the recordings of the same application id.
    assert bp["application_id"] == recording.application_id == APPLICATION_ID
    assert bp["panels"]["time_panel"]["timeline"] == ["time"]


def test_blueprint_layout(rrd, runs):
    root = read_blueprint(rrd)["root"]
    assert root["kind"] == "horizontal" and len(root["children"]) == 2
    left, right = root["children"]
    assert left["kind"] == right["kind"] == "vertical"
    by_origin = {}
    for v in views(root):
        by_origin.setdefault(v["origin"], []).append(v)
    # Phase plane: one 2D view per rule, the sets and that rule's pairs (both tunings).
    phase = left["children"][0]
    assert phase["kind"] == "horizontal"
    rules = sorted({rule for rule, _ in runs})
    assert sorted(v["name"].rsplit(": ", 1)[1] for v in phase["children"]) == \
        [f"{r} rule" for r in rules]
    for v, rule in zip(phase["children"], rules, strict=True):
        assert v["class"] == "2D" and v["origin"] == "/"
        assert v["contents"] == ["/phase/sets/**", "/phase/axes/**", f"/phase/{rule}/**"]
        (x_range, y_range), = ((b["x_range"], b["y_range"])
                                for b in v["properties"]["VisualBounds2D"]["range"])
        assert x_range[0] < 0.0 < x_range[1] and y_range[0] < 0.0 < y_range[1]
    # Fig. 3 of the selected trial, one view per actuator, named after the trial.
    rule, tuning, trial = SELECTED
    for a in ("a", "e"):
        (v,) = by_origin[f"/inputs/{a}"]
        assert v["class"] == "TimeSeries" and v["contents"] == ["$origin/**"]
        assert f"({rule}, {tuning}, trial {trial})" in v["name"]
    # Margins of all trials on one plot, the zero line inside its initial range.
    (v,) = by_origin["/margins"]
    assert v in left["children"] and v["class"] == "TimeSeries"
    lo, hi = v["properties"]["ScalarAxis"]["range"][0]
    assert lo < 0.0 < hi
    assert v["properties"]["PlotLegend"]["visible"] == [False]
    (span,) = v["properties"]["TimeAxis"]["view_range"]  # in ns
    assert span["start"] == 0
    assert span["end"] == round(1e9 * max(t.time[-1] for v in runs.values() for t in v
                                          if t.reached_target))


def test_views_select_the_logged_entities(rrd, runs):
    """Every view shows something, and a rule's phase view shows only that rule."""
    from rerun.chunk import RrdReader

    entities = {c.entity_path.lstrip("/") for c in RrdReader(str(rrd)).stream().to_chunks()}
    for v in views(read_blueprint(rrd)["root"]):
        queries = [q.replace("$origin", v["origin"].rstrip("/")) for q in v["contents"]]
        shown = {e for e in entities if any(selects(q, e) for q in queries)}
        assert shown, v["name"]
        if v["class"] == "2D":
            rule = v["contents"][2].split("/")[2]
            assert {e.split("/")[1] for e in shown} == {"sets", "axes", rule}
            assert {f"phase/{rule}/{t}/trials" for r, t in runs if r == rule} <= shown
    series = read_series(rrd)
    assert {e for e in series if e.startswith("margins/")} == \
        {f"margins/{r}/{t}/{s}" for r, t in runs for s in "XC"} | {"margins/zero"} | \
        {"margins/selected/X", "margins/selected/C"}
    assert {e for e in series if e.startswith("inputs/")} == \
        {f"inputs/{a}/{k}" for a in "ae" for k in "uq"}


def test_inputs_are_the_selected_trial_in_seconds(rrd, runs):
    rule, tuning, trial = SELECTED
    traj = runs[(rule, tuning)][trial]
    series = read_series(rrd)
    for a, j in (("e", 0), ("a", 1)):
        for kind, values in (("u", traj.u[:, j]), ("q", traj.q[:, j])):
            s = series[f"inputs/{a}/{kind}"]
            assert np.array_equal(s.values, values)
            assert np.array_equal(s.step, np.arange(len(values)))
            np.testing.assert_allclose(s.time, s.step * traj.dt, rtol=0, atol=1e-9)


def test_margins_are_the_worst_trial_and_the_selected_one(rrd, runs):
    """margins/{rule}/{tuning}/{X,C} is, at each step, the smallest margin over the trials
    still running (recomputed here trial by trial); margins/selected/* is the Fig. 3
    trial's own."""
    series = read_series(rrd)
    for (rule, tuning), trajs in runs.items():
        for s in ("X", "C"):
            back = series[f"margins/{rule}/{tuning}/{s}"]
            n = max(len(t.x) for t in trajs)
            want = [min(getattr(t, f"margin_{s}")[k] for t in trajs if len(t.x) > k)
                    for k in range(n)]
            assert np.array_equal(back.step, np.arange(n))
            np.testing.assert_allclose(np.ravel(back.values), want, rtol=0, atol=0)
            np.testing.assert_allclose(back.time, back.step * trajs[0].dt, rtol=0, atol=1e-9)
    sel = runs[SELECTED[:2]][SELECTED[2]]
    for s in ("X", "C"):
        back = series[f"margins/selected/{s}"]
        assert np.array_equal(np.ravel(back.values), getattr(sel, f"margin_{s}"))


def test_the_phase_planes_have_axes_in_m_and_m_per_s(rrd):
    labels = read_static(rrd, "phase/axes/ticks", "Points2D:labels")
    assert "-50 m" in labels and "0 m" in labels and "2 m/s" in labels and "8 m/s" in labels
    names = read_static(rrd, "phase/axes/names", "Points2D:labels")
    assert names == ["position y [m]", "velocity y' [m/s]"]


def test_the_zero_line_spans_the_longest_trial(rrd, runs):
    series = read_series(rrd)
    zero = series["margins/zero"]
    t_end = max(len(t.x) for v in runs.values() for t in v) - 1
    assert np.array_equal(zero.values, [0.0, 0.0]) and list(zero.step) == [0, 1]
    np.testing.assert_allclose(zero.time, [0.0, t_end * runs[SELECTED[:2]][0].dt])


def test_phase_plane_is_the_trajectories_and_sets(rrd, runs, design):
    X_proj, C_proj = phase_plane(design.X_rci, design.C)
    for name, P in (("X", X_proj), ("C", C_proj)):
        (strip,) = read_static(rrd, f"phase/sets/{name}", "LineStrips2D:strips")
        np.testing.assert_allclose(strip, polygon(P.vertices), rtol=1e-6)  # stored as f32
    for (rule, tuning), trajs in runs.items():
        strips = read_static(rrd, f"phase/{rule}/{tuning}/trials", "LineStrips2D:strips")
        assert len(strips) == len(trajs)
        for strip, t in zip(strips, trajs, strict=True):
            assert np.array_equal(np.array(strip, dtype=np.float32), t.x[:, :2].astype(np.float32))
        outside = np.vstack([t.x[t.margin_C < 0, :2] for t in trajs])
        if len(outside):
            pts = read_static(rrd, f"phase/{rule}/{tuning}/outside_C", "Points2D:positions")
            np.testing.assert_allclose(pts, outside, rtol=1e-6)
        else:
            with pytest.raises(KeyError):
                read_static(rrd, f"phase/{rule}/{tuning}/outside_C", "Points2D:positions")
    # The velocity axis is flipped (rerun draws y down) and stretched for display only.
    (mat,) = read_static(rrd, "phase", "Transform3D:mat3x3")
    assert np.array_equal(np.reshape(mat, (3, 3)), np.diag([1.0, -VELOCITY_SCALE, 1.0]))


def test_unknown_selected_trial_is_refused(runs, design, tmp_path):
    with pytest.raises(ValueError, match="not in runs"):
        write_recording(tmp_path / "x.rrd", runs, *phase_plane(design.X_rci, design.C),
                        selected=("designed", "slow", 3))


def test_the_worst_case_is_drawn_with_its_witness_plant(runs, design, tmp_path):
    """Given the worst case, each rule's phase view also shows its worst-case strips, and
    the witness's plant per step (scaled to the box) gets its own time-series view."""
    from softland.study.recording import Witness

    worst = {k: v[:2] for k, v in runs.items()}  # any trajectories: the layout is tested
    tr = runs[("naive", "fast")][0]
    scaled = {n: np.linspace(0.0, 1.0, tr.steps) for n in ("m", "b", "k_a", "k_e")}
    path = tmp_path / "w.rrd"
    write_recording(path, runs, *phase_plane(design.X_rci, design.C), selected=SELECTED,
                    worst=worst, witness=Witness("(naive, fast, start 0)", tr, scaled))
    for (rule, tuning), trajs in worst.items():
        strips = read_static(path, f"phase/{rule}/{tuning}/worst", "LineStrips2D:strips")
        assert len(strips) == len(trajs)
    series = read_series(path)
    for n, values in scaled.items():
        np.testing.assert_allclose(series[f"worst_case/plant/{n}"].values, values)
    (v,) = [v for v in views(read_blueprint(path)["root"]) if v["origin"] == "/worst_case"]
    assert v["class"] == "TimeSeries" and "(naive, fast, start 0)" in v["name"]

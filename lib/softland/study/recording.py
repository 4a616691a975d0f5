"""rerun recordings of closed-loop trials that open into a dashboard: all rerun calls live here.

rerun's API moves between releases (0.41 removed ``set_time_sequence``, ``rr.Scalar``
and ``rr.dataframe``), so the version is pinned and this module is the only place that
touches it. Series are logged whole with ``send_columns`` (one ``rr.log`` per sample
would cost more than the MPC step), and the phase-plane paths of a (rule, tuning) pair
are one ``LineStrips2D`` with one strip per trial. Open a file with ``rerun <file>.rrd``.

Entity layout (time series on the timelines ``time``, a duration t = k dt in seconds,
and ``step``, the sample index k)::

    phase                                         display transform, see VELOCITY_SCALE
    phase/sets/X, phase/sets/C                    projected sets (static closed strips)
    phase/{rule}/{tuning}/trials                  (y, y') of every trial (static strips)
    phase/{rule}/{tuning}/outside_{C,X}           samples outside C, X (static, if any)
    phase/{rule}/{tuning}/selected                state of the selected trial over time
    phase/axes                                    axes with ticks in m and m/s (static)
    inputs/{a,e}/{u,q}                            requested u, implemented q of that trial
    margins/{rule}/{tuning}/{X,C}                 the smallest margin to X, to C over the
                                                  pair's trials still running (worst trial)
    margins/selected/{X,C}                        the margins of the selected trial
    margins/zero                                  the zero line: below it, the state left
    phase/{rule}/{tuning}/worst                   the worst case: each start under the plants
                                                  the adversary chose (static strips, if given)
    worst_case/plant/{m,b,k_a,k_e}                one witness's plant per step, each parameter
                                                  scaled to its interval (0 lower, 1 upper)
    key                                           colour key of the dashboard (markdown)

The blueprint stored with the recording (a separate blueprint store with the same
application id in the same file) lays these out as the
dashboard: the phase plane per rule as in Fig. 2, with axes, Fig. 3 for the selected
trial, and per (rule, tuning) the worst margin over its trials on one plot (eight lines
and the selected trial's, not one line per trial).
"""

from __future__ import annotations

from pathlib import Path
from typing import NamedTuple

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from softland.polyhedra import Polytope, polygon
from softland.simulation import Trajectory

APPLICATION_ID = "softland"
RECORDING_ID = "softland-montecarlo"
TIMELINE = "time"

#: (rule, tuning) -> RGB. The tuning picks the hue family as in Fig. 2 (fast warm, slow
#: cool), the rule the shade (designed saturated, naive light), so the four pairs stay
#: apart on one plot; bright enough for the viewer's dark background.
COLORS = {("designed", "fast"): (230, 50, 50), ("naive", "fast"): (255, 175, 80),
          ("designed", "slow"): (60, 130, 255), ("naive", "slow"): (130, 225, 235)}
COLOR_NAMES = {("designed", "fast"): "red", ("naive", "fast"): "orange",
               ("designed", "slow"): "blue", ("naive", "slow"): "cyan"}
SET_COLORS = {"X": (200, 200, 200), "C": (120, 200, 120)}
OUTSIDE_COLORS = {"C": (255, 235, 0), "X": (255, 0, 255)}
#: The worst-case trajectories: white-ish, thin, over the Monte Carlo's colours.
WORST_COLOR = (235, 235, 235)
#: The witness's parameters per step: one colour each.
PLANT_COLORS = {"m": (255, 120, 120), "b": (150, 150, 150), "k_a": (120, 200, 255),
                "k_e": (255, 210, 90)}
INPUT_COLORS = {"u": (80, 160, 255), "q": (255, 150, 40)}  # Fig. 3: tab:blue, tab:orange
ACTUATORS = {"a": (1, "pneumatic"), "e": (0, "electric")}  # column of u, q; Fig. 3 order
#: The 2D view keeps one unit of both axes the same length on screen; positions span
#: ~60 m and velocities ~10 m/s, so the velocity axis is drawn this many times longer.
#: Only the display is scaled (a transform on ``phase``): logged values are in m and m/s.
VELOCITY_SCALE = 5.0
#: What the phase-plane views show, in (m, m/s): Fig. 2's axes.
PHASE_BOUNDS = ((-56.0, 5.0), (-1.2, 9.5))
#: Series widths in UI points: margins to X thick, to C thin, so the two stay apart.
MARGIN_WIDTHS = {"X": 1.6, "C": 0.7}
#: The margins plot opens on this range, stretched down to 1.5x the lowest margin.
MARGIN_ZOOM = (-0.05, 0.5)


def _times(n: int, dt: float) -> list[rr.TimeColumn]:
    """Index columns of n samples k = 0..n-1: ``step`` k and ``time`` k dt in seconds."""
    steps = np.arange(n)
    return [rr.TimeColumn("step", sequence=steps),
            rr.TimeColumn(TIMELINE, duration=steps * dt)]


def worst_margin(trajectories: list[Trajectory], s: str) -> np.ndarray:
    """At each step k, the smallest margin to ``s`` ("X" or "C") over the trials still
    running at k (a trial ends at the target): the pair's worst trial, step by step."""
    n = max(len(t.x) for t in trajectories)
    out = np.full(n, np.inf)
    for t in trajectories:
        m = getattr(t, f"margin_{s}")
        out[: len(m)] = np.minimum(out[: len(m)], m)
    return out


#: Tick spacing on the phase-plane axes (m, m/s).
PHASE_TICKS = (10.0, 2.0)


def _landed_span(runs: dict[tuple[str, str], list[Trajectory]]) -> float:
    """Seconds up to the end of the longest trial that reached the target (else of all)."""
    trials = [t for v in runs.values() for t in v]
    landed = [t for t in trials if t.reached_target] or trials
    return max(t.time[-1] for t in landed)


def _pair_label(rule: str, tuning: str) -> str:
    return f"{rule}, {tuning}"


def _key(runs: dict[tuple[str, str], list[Trajectory]], selected: tuple[str, str, int],
         witness: Witness | None = None) -> str:
    """Markdown colour key of the dashboard."""
    rows = "\n".join(
        f"| {COLOR_NAMES[k]} | {k[0]} | {k[1]} | {len(v)} | "
        f"{sum(t.violated_X for t in v)} | {sum(t.left_C for t in v)} |"
        for k, v in runs.items())
    rule, tuning, trial = selected
    return (
        "| colour | rule | tuning | trials | left X | left C |\n|---|---|---|---|---|---|\n"
        f"{rows}\n\n"
        "Phase plane: X grey, C green; samples outside C yellow, outside X magenta; the "
        "white dot is the state of the Fig. 3 trial at the time cursor. The velocity axis "
        f"is drawn {VELOCITY_SCALE:g}x (display only). Margins: per pair, the smallest over "
        "its trials still running (the worst trial at each time), to X thick, to C thin; "
        "white: the Fig. 3 trial's; below the zero line a state is outside. "
        f"Fig. 3: {rule}, {tuning}, trial {trial}; time in seconds."
        + ("" if witness is None else
           f"\n\nWorst case (light grey strips): every start under the plants the adversary "
           f"chose against that rule; the plant view shows the witness {witness.label}, "
           "each parameter scaled to its interval (0: lower bound, 1: upper)."))


class Witness(NamedTuple):
    """The witness whose plant per step the dashboard plots: its label, its trajectory
    and its parameters per step, scaled to the box (0 lower bound, 1 upper)."""

    label: str
    trajectory: Trajectory
    scaled: dict[str, np.ndarray]


def dashboard(runs: dict[tuple[str, str], list[Trajectory]],
              selected: tuple[str, str, int], witness: Witness | None = None) -> rrb.Blueprint:
    """The blueprint of the recording: phase planes, Fig. 3 and the margins.

    Parameters
    ----------
    runs
        (rule, tuning) -> trajectories, as written by :func:`write_recording`.
    selected
        (rule, tuning, trial index) of the trial whose inputs are shown (Fig. 3).

    Returns
    -------
    rerun.blueprint.Blueprint
        Left: one phase-plane view per rule (both tunings, as Fig. 2) above the margins
        of all trials; right: the inputs of the selected trial per actuator and the key.
    """
    (x0, x1), (v0, v1) = PHASE_BOUNDS
    bounds = rrb.VisualBounds2D(x_range=[x0, x1],
                                y_range=[-VELOCITY_SCALE * v1, -VELOCITY_SCALE * v0])
    rules = list(dict.fromkeys(rule for rule, _ in runs))
    phase = [rrb.Spatial2DView(
        name=f"phase plane (y, y'): {rule} rule", origin="/",
        contents=["/phase/sets/**", "/phase/axes/**", f"/phase/{rule}/**"],
        visual_bounds=bounds)
        for rule in rules]
    rule, tuning, trial = selected
    inputs = [rrb.TimeSeriesView(
        name=f"Fig. 3 {name}: requested u_{a}, implemented q_{a} ({rule}, {tuning}, "
             f"trial {trial})",
        origin=f"/inputs/{a}", plot_legend=rrb.PlotLegend(corner="RightTop"))
        for a, (_, name) in ACTUATORS.items()]
    # Exits are shallow (a few hundredths) next to margins of up to a few units: open
    # the plot zoomed onto the zero line (scroll out for the rest).
    lowest = min(min(t.margin_X.min(), t.margin_C.min()) for v in runs.values() for t in v)
    margins = rrb.TimeSeriesView(
        name="smallest margin to X (thick) and C (thin) over each pair's trials [m, m/s, "
             "unit rows]; white: the Fig. 3 trial; zoomed on 0", origin="/margins",
        axis_y=rrb.ScalarAxis(range=(min(MARGIN_ZOOM[0], 1.5 * lowest), MARGIN_ZOOM[1])),
        # A trial that never lands runs to max_steps; open on the landed trials' span.
        axis_x=rrb.TimeAxis(view_range=rr.TimeRange(
            start=rrb.TimeRangeBoundary.absolute(seconds=0.0),
            end=rrb.TimeRangeBoundary.absolute(seconds=_landed_span(runs)))),
        # Eleven lines: the key view names the colours; a legend would cover the zero line.
        plot_legend=rrb.PlotLegend(visible=False))
    key = rrb.TextDocumentView(name="key", origin="/key")
    right = [*inputs, key]
    if witness is not None:
        right.insert(2, rrb.TimeSeriesView(
            name=f"worst case: the plant per step of the witness {witness.label} (0 lower "
                 "bound, 1 upper)", origin="/worst_case",
            axis_y=rrb.ScalarAxis(range=(-0.1, 1.1)),
            plot_legend=rrb.PlotLegend(corner="RightBottom")))
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(rrb.Horizontal(*phase), margins, row_shares=[3, 2]),
            rrb.Vertical(*right, row_shares=[2, 2, 2, 1] if witness else [2, 2, 1]),
            column_shares=[3, 2]),
        rrb.TimePanel(timeline=TIMELINE, state="collapsed"),
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
        auto_views=False, auto_layout=False)


def _log_axes(rec: rr.RecordingStream) -> None:
    """Axes of the phase planes in (m, m/s): y' = 0 and y = 0 within PHASE_BOUNDS, ticks
    every PHASE_TICKS with their values as labels, and the axis names."""
    (x0, x1), (v0, v1) = PHASE_BOUNDS
    grey = (150, 150, 150)
    rec.log("phase/axes/lines", rr.LineStrips2D(
        [[[x0, 0.0], [x1, 0.0]], [[0.0, v0], [0.0, v1]]], colors=[grey],
        radii=rr.Radius.ui_points(0.75)), static=True)
    dy, dv = PHASE_TICKS
    ys = np.arange(np.ceil(x0 / dy) * dy, x1, dy)
    vs = np.arange(np.ceil(v0 / dv) * dv, v1, dv)
    vs = vs[vs != 0.0]
    rec.log("phase/axes/ticks", rr.Points2D(
        np.r_[np.c_[ys, np.zeros_like(ys)], np.c_[np.zeros_like(vs), vs]], colors=[grey],
        radii=rr.Radius.ui_points(2.0),
        labels=[f"{y:g} m" for y in ys] + [f"{v:g} m/s" for v in vs], show_labels=True),
        static=True)
    rec.log("phase/axes/names", rr.Points2D(
        [[0.5 * (x0 + x1), -0.8], [-9.0, v1 - 0.5]], colors=[grey],
        radii=rr.Radius.ui_points(0.1),
        labels=["position y [m]", "velocity y' [m/s]"], show_labels=True), static=True)


def write_recording(path: Path, runs: dict[tuple[str, str], list[Trajectory]],
                    X_proj: Polytope, C_proj: Polytope,
                    selected: tuple[str, str, int],
                    worst: dict[tuple[str, str], list[Trajectory]] | None = None,
                    witness: Witness | None = None) -> None:
    """Write the trials of ``runs`` and the dashboard blueprint to an .rrd file.

    Parameters
    ----------
    path
        The .rrd file (its folder is created).
    runs
        (rule, tuning) -> trajectories.
    X_proj, C_proj
        X (or X_rci) and C projected onto (position, velocity).
    selected
        (rule, tuning, trial index) of the trial of Fig. 3.
    worst, witness
        The worst case (:func:`softland.study.worst_case.replay`): (rule, tuning) -> the
        trajectories under the adversary's plants, drawn in the phase planes; and one
        witness whose plant per step gets a view of its own.
    """
    rule_s, tuning_s, trial_s = selected
    if not 0 <= trial_s < len(runs[(rule_s, tuning_s)]):
        raise ValueError(f"selected trial {selected} is not in runs")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    rec = rr.RecordingStream(APPLICATION_ID, recording_id=RECORDING_ID)
    rec.save(str(path), default_blueprint=dashboard(runs, selected, witness))
    # The small views first: the viewer shows the key and Fig. 3 while the rest arrives.
    rec.log("key", rr.TextDocument(_key(runs, selected, witness),
                                   media_type=rr.MediaType.MARKDOWN), static=True)
    if witness is not None:
        for name, values in witness.scaled.items():
            entity = f"worst_case/plant/{name}"
            rec.log(entity, rr.SeriesLines(colors=[PLANT_COLORS[name]], widths=[1.5],
                                           names=[name], interpolation_mode="StepAfter"),
                    static=True)
            rec.send_columns(entity, indexes=_times(len(values), witness.trajectory.dt),
                             columns=rr.Scalars.columns(scalars=values))
    traj = runs[(rule_s, tuning_s)][trial_s]
    for a, (j, _) in ACTUATORS.items():
        for kind, values in (("u", traj.u[:, j]), ("q", traj.q[:, j])):
            entity = f"inputs/{a}/{kind}"
            what = "requested" if kind == "u" else "implemented"
            # Step after: an input is held over its sample interval, as Fig. 3 draws it.
            rec.log(entity, rr.SeriesLines(colors=[INPUT_COLORS[kind]], widths=[1.5],
                                           names=[f"{what} {kind}_{a}"],
                                           interpolation_mode="StepAfter"), static=True)
            rec.send_columns(entity, indexes=_times(len(values), traj.dt),
                             columns=rr.Scalars.columns(scalars=values))

    # y down in rerun's 2D views: flip and stretch the velocity axis, for display only.
    rec.log("phase", rr.Transform3D(mat3x3=np.diag([1.0, -VELOCITY_SCALE, 1.0])), static=True)
    for name, P in (("X", X_proj), ("C", C_proj)):
        rec.log(f"phase/sets/{name}", rr.LineStrips2D(
            [polygon(P.vertices)], colors=[SET_COLORS[name]],
            radii=rr.Radius.ui_points(1.5), labels=[name], show_labels=True), static=True)
    _log_axes(rec)
    selected_entity = f"phase/{rule_s}/{tuning_s}/selected"
    rec.log(selected_entity, rr.Points2D.from_fields(
        colors=[(255, 255, 255)], radii=rr.Radius.ui_points(4.0)), static=True)
    rec.send_columns(selected_entity, indexes=_times(len(traj.x), traj.dt),
                     columns=rr.Points2D.columns(positions=traj.x[:, :2]))
    for (rule, tuning), trajectories in runs.items():
        color, label = COLORS[(rule, tuning)], _pair_label(rule, tuning)
        rec.log(f"phase/{rule}/{tuning}/trials", rr.LineStrips2D(
            [t.x[:, :2] for t in trajectories], colors=[color],
            radii=rr.Radius.ui_points(0.5),
            labels=[f"{label}, trial {i}" for i in range(len(trajectories))],
            show_labels=False), static=True)
        for s in ("C", "X"):  # outside X is also outside C (C is in X): X drawn on top
            outside = np.vstack([t.x[t.margin_C < 0.0 if s == "C" else t.margin_X < 0.0, :2]
                                 for t in trajectories])
            if len(outside):
                rec.log(f"phase/{rule}/{tuning}/outside_{s}", rr.Points2D(
                    outside, colors=[OUTSIDE_COLORS[s]], radii=rr.Radius.ui_points(2.5)),
                    static=True)

    for (rule, tuning), trajectories in (worst or {}).items():
        rec.log(f"phase/{rule}/{tuning}/worst", rr.LineStrips2D(
            [t.x[:, :2] for t in trajectories], colors=[WORST_COLOR],
            radii=rr.Radius.ui_points(0.4),
            labels=[f"worst case {_pair_label(rule, tuning)}, start {i}"
                    for i in range(len(trajectories))], show_labels=False), static=True)

    t_max = max(len(t.x) for v in runs.values() for t in v)
    rec.log("margins/zero", rr.SeriesLines(colors=[(255, 255, 255)], widths=[1.0],
                                           names=["0"]), static=True)
    rec.send_columns("margins/zero", indexes=_times(2, (t_max - 1) * traj.dt),
                     columns=rr.Scalars.columns(scalars=[0.0, 0.0]))
    for (rule, tuning), trajectories in runs.items():
        color, label = COLORS[(rule, tuning)], _pair_label(rule, tuning)
        # The worst trial at each step: readable where 800 overlapping lines were not; a
        # crossing of the zero line is a crossing by some trial (which one: the key).
        for s in ("X", "C"):
            worst = worst_margin(trajectories, s)
            entity = f"margins/{rule}/{tuning}/{s}"
            rec.log(entity, rr.SeriesLines(colors=[color], widths=[MARGIN_WIDTHS[s]],
                                           names=[f"{label}: smallest margin to {s}"]),
                    static=True)
            rec.send_columns(entity, indexes=_times(len(worst), traj.dt),
                             columns=rr.Scalars.columns(scalars=worst))
    for s in ("X", "C"):
        values = getattr(traj, f"margin_{s}")
        entity = f"margins/selected/{s}"
        rec.log(entity, rr.SeriesLines(colors=[(255, 255, 255)], widths=[MARGIN_WIDTHS[s]],
                                       names=[f"Fig. 3 trial: margin to {s}"]), static=True)
        rec.send_columns(entity, indexes=_times(len(values), traj.dt),
                         columns=rr.Scalars.columns(scalars=values))
    rec.flush()
    rec.disconnect()

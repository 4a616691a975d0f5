"""rerun recordings of closed-loop trials: all rerun calls of softland live here.

rerun's API moves between releases (0.41 removed ``set_time_sequence``, ``rr.Scalar``
and ``rr.dataframe``), so the version is pinned and this module is the only place that
touches it. Whole series are logged with ``send_columns`` after a trial (one ``rr.log``
per sample would cost more than the MPC step). Open a file with ``rerun <file>.rrd``.

Entity layout::

    sets/X, sets/C                                  projected sets (static line strips)
    {rule}/{tuning}/trial_{i}/{series}              time series on timelines "step", "time"
    {rule}/{tuning}/phase/trial_{i}                 (y, y') trajectory (static line strip)

with series ``x/position``, ``x/velocity``, ``x/filter``, ``u/e``, ``u/a``, ``q/e``,
``q/a``, ``w/e``, ``w/a``, ``margin/X``, ``margin/C``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import rerun as rr

from softland.simulation import Trajectory
from softland.polyhedra import polygon
from softland.polyhedra import Polytope

APPLICATION_ID = "softland"


def series(traj: Trajectory) -> dict[str, np.ndarray]:
    """The logged series of one trial; state-like series have one more sample than inputs."""
    return {
        "x/position": traj.x[:, 0], "x/velocity": traj.x[:, 1], "x/filter": traj.x[:, 2],
        "u/e": traj.u[:, 0], "u/a": traj.u[:, 1], "q/e": traj.q[:, 0], "q/a": traj.q[:, 1],
        "w/e": traj.w[:, 0], "w/a": traj.w[:, 1],
        "margin/X": traj.margin_X, "margin/C": traj.margin_C,
    }


def write_recording(path: Path, runs: dict[tuple[str, str], list[Trajectory]],
                    X_proj: Polytope, C_proj: Polytope) -> None:
    """Write every trial of ``runs`` ((rule, tuning) -> trajectories) to an .rrd file."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    rec = rr.RecordingStream(APPLICATION_ID, recording_id="softland-montecarlo")
    rec.save(str(path))
    for name, P in (("sets/X", X_proj), ("sets/C", C_proj)):
        rec.log(name, rr.LineStrips2D([polygon(P.vertices)]), static=True)
    for (rule, tuning), trajectories in runs.items():
        for i, traj in enumerate(trajectories):
            base = f"{rule}/{tuning}/trial_{i:03d}"
            for key, values in series(traj).items():
                steps = np.arange(len(values))
                rec.send_columns(
                    f"{base}/{key}",
                    indexes=[rr.TimeColumn("step", sequence=steps),
                             rr.TimeColumn("time", duration=steps * traj.dt)],
                    columns=rr.Scalars.columns(scalars=values))
            rec.log(f"{rule}/{tuning}/phase/trial_{i:03d}",
                    rr.LineStrips2D([traj.x[:, :2]]), static=True)
    rec.flush()
    rec.disconnect()


def read_series(path: Path) -> dict[str, np.ndarray]:
    """Read the scalar series of a recording back: entity path -> values ordered by step."""
    from rerun.chunk import RrdReader

    out: dict[str, list[tuple[int, float]]] = {}
    for chunk in RrdReader(str(path)).stream().to_chunks():
        if chunk.is_static or "step" not in chunk.timeline_names:
            continue
        batch = chunk.to_record_batch()
        steps = batch.column("step").to_pylist()
        values = [v[0] for v in batch.column("Scalars:scalars").to_pylist()]
        out.setdefault(chunk.entity_path.lstrip("/"), []).extend(zip(steps, values))
    return {k: np.array([v for _, v in sorted(pairs)]) for k, pairs in out.items()}

"""The fingertips' timed trajectory in an engine, and what a replay records.

A replay has four phases: ``settle`` (the fingertips wait at the start while the object comes
to rest under gravity), ``motion`` (they follow the scene's motion at a constant speed in the
plan's coordinates), ``lift`` (both rise further by ``extra_lift`` along +y, to show that the
object comes off the table with them) and ``hold`` (they stand still; a held object stays put).
The motion is quasi-static when halving ``speed`` leaves the recorded forces along the path
unchanged (checked by ``benchmarks/engine_validation.py --speeds``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

PHASES = ("settle", "motion", "lift", "hold")


@dataclass(frozen=True)
class Timing:
    """How a scene is driven in an engine.

    Attributes
    ----------
    speed : float
        Speed along the motion in the plan's coordinates (m/s): |dPsi/dt| or |dPhi/dt|.
    settle : float
        Time at rest before the motion (s).
    extra_lift : float
        Rise of both fingertips after the goal (m).
    hold : float
        Time the fingertips stand still at the end (s).
    """

    speed: float = 0.005
    settle: float = 0.5
    extra_lift: float = 0.005
    hold: float = 1.0

    def durations(self, path_length: float) -> dict:
        """Duration (s) of every phase."""
        return {"settle": self.settle, "motion": path_length / self.speed,
                "lift": self.extra_lift / self.speed, "hold": self.hold}


def fingertip_schedule(scene, timing: Timing, times: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Fingertip centres at ``times``, the phase of each time and the motion fraction.

    Returns
    -------
    centres : (k, 2, 3) ndarray (m)
    phase : (k,) int ndarray, indices into :data:`PHASES`
    fraction : (k,) ndarray, the arc-length fraction of the motion done (1 after it)
    """
    d = timing.durations(scene.path_length)
    t1 = d["settle"]
    t2 = t1 + d["motion"]
    t3 = t2 + d["lift"]
    times = np.asarray(times, float)
    fraction = np.clip((times - t1) / max(d["motion"], 1e-300), 0.0, 1.0)
    centres = scene.centres_at(fraction)
    rise = np.clip((times - t2) / max(d["lift"], 1e-300), 0.0, 1.0) * timing.extra_lift
    centres = centres + rise[:, None, None] * np.array([0.0, 1.0, 0.0])
    phase = np.searchsorted(np.array([t1, t2, t3]), times, side="right")
    return centres, phase, fraction


def total_time(scene, timing: Timing) -> float:
    """End of the hold (s)."""
    return float(sum(timing.durations(scene.path_length).values()))


def write_trajectory(scene, timing: Timing, path: Path, every: float) -> Path:
    """The fingertip centres (m) against time (s) as CSV, one row per ``every`` seconds."""
    times = np.arange(0.0, total_time(scene, timing) + 0.5 * every, every)
    centres, phase, fraction = fingertip_schedule(scene, timing, times)
    rows = np.column_stack([times, phase, fraction, centres.reshape(len(times), 6)])
    np.savetxt(path, rows, delimiter=",", fmt="%.9g",
               header="time_s,phase,fraction,finger1_x,finger1_y,finger1_z,finger2_x,finger2_y,finger2_z", comments="")
    return path


@dataclass
class Record:
    """What an engine replay records, one row per recorded step (SI units, forces on the object).

    Attributes
    ----------
    time : (k,) s
    phase : (k,) int, indices into :data:`PHASES`
    fraction : (k,) motion fraction
    centres : (k, 2, 3) fingertip centres (m)
    finger_force : (k, 2, 3) total contact force of each fingertip on the object (N)
    finger_normal : (k, 2) its normal part (N), summed over the contacts
    finger_tangential : (k, 2) its tangential part's magnitude (N)
    slip_speed : (k, 2) force-weighted tangential speed of the object relative to the fingertip
        at its contacts (m/s)
    table_force : (k, 3) total table force on the object (N)
    height : (k,) height of the object's centre of mass (m)
    lowest : (k,) lowest point of the object (m)
    """

    time: list = field(default_factory=list)
    phase: list = field(default_factory=list)
    fraction: list = field(default_factory=list)
    centres: list = field(default_factory=list)
    finger_force: list = field(default_factory=list)
    finger_normal: list = field(default_factory=list)
    finger_tangential: list = field(default_factory=list)
    slip_speed: list = field(default_factory=list)
    table_force: list = field(default_factory=list)
    height: list = field(default_factory=list)
    lowest: list = field(default_factory=list)

    def arrays(self) -> dict:
        """Every field as an ndarray."""
        return {k: np.asarray(v, float if k != "phase" else int) for k, v in self.__dict__.items()}

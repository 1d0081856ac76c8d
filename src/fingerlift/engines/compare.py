"""An engine replay beside fingerlift's prediction: the comparison JSON and its figure.

Engine quantities, from a :class:`~fingerlift.engines.timeline.Record`:

* lift-off: the first motion fraction at which the table force falls below
  :data:`LIFT_TOL` of the weight;
* slip onset: the first motion fraction at which a fingertip's contacts slide, i.e. their
  force-weighted tangential speed relative to the fingertip, integrated over the next
  :data:`SLIP_WINDOW` of the motion, exceeds :data:`SLIP_RATIO` times the fingertip's own travel
  there (a sticking contact creeps far slower in both engines' regularised
  friction; a slipping one moves at the order of the fingertip speed); ``slip_in_lift`` is
  each fingertip's slip (m) during the extra lift;
* friction use: |f_t| / (mu f_n) of each fingertip's summed contact force; ``cone_onset`` is,
  per fingertip, the first motion fraction where it reaches :data:`CONE_USE` (the force at the
  cone's edge, where a Coulomb contact starts to slip, to the engines' regularisation);
  both slip and friction use count only where the fingertip presses with more than
  :data:`TOUCH_TOL` of the weight;
* lifted and held: at the end of the hold the table carries under :data:`LIFT_TOL` of the
  weight and the object is still at least half of the extra lift above its height at the goal
  (``end.creep_speed`` is how fast it sank through the fingertips during the hold: friction
  creep).
"""

from __future__ import annotations

import math

import numpy as np

from .timeline import PHASES

#: table force (of the weight) under which the object is off the table
LIFT_TOL = 0.01
#: relative tangential speed (of the fingertip's speed) above which a contact slides
SLIP_RATIO = 0.25
#: normal force (of the weight) above which a fingertip's slip and friction use count (the first
#: touch, at a vanishing force, slides by the contact's own regularisation)
TOUCH_TOL = 0.05
#: how much of the motion a slip must last to count as its onset
SLIP_WINDOW = 0.02
#: friction use |f_t| / (mu f_n) from which a fingertip counts as at its cone (``cone_onset``):
#: both engines regularise friction, so a contact sliding at its cone presses a little inside it
CONE_USE = 0.85


def _first(values, condition):
    idx = np.flatnonzero(condition)
    return None if len(idx) == 0 else float(values[idx[0]])


def _slip_onset(fraction, slip, drive, window: float | None = None):
    """The first fraction from which the contacts slide by more than :data:`SLIP_RATIO` of the
    fingertip's own travel over the next ``window`` of the motion (slip and travel per row
    summed: an intermittent slide counts, a lone spike such as the first touch does not); None
    when never."""
    window = SLIP_WINDOW if window is None else window
    for i in range(len(fraction)):
        ahead = (fraction >= fraction[i]) & (fraction <= fraction[i] + window)
        travel = drive[ahead].sum()
        if travel > 0 and slip[i] > 0 and slip[ahead].sum() > SLIP_RATIO * travel:
            return float(fraction[i])
    return None


def engine_summary(scene, rec: dict, timing) -> dict:
    """The engine's lift-off, slip onset, peak force and end state (see the module docstring)."""
    w = scene.weight
    phase = rec["phase"]
    motion = phase == PHASES.index("motion")
    frac = rec["fraction"]
    table = rec["table_force"][:, 1]
    force = rec["finger_force"][:, :, :scene.dim]
    dt = np.diff(rec["time"], prepend=rec["time"][0] - (rec["time"][1] - rec["time"][0]))
    drive = np.linalg.norm(np.diff(rec["centres"], axis=0, prepend=rec["centres"][:1]), axis=2) / dt[:, None]
    touching = rec["finger_normal"] > TOUCH_TOL * w
    slip = np.where(touching, rec["slip_speed"], 0.0) * dt[:, None]
    use = np.divide(rec["finger_tangential"], scene.mu * rec["finger_normal"], out=np.zeros_like(drive),
                    where=touching & (scene.mu > 0))
    goal = np.flatnonzero(phase >= PHASES.index("lift"))
    h_goal = rec["height"][goal[0]] if len(goal) else rec["height"][-1]
    hold = np.flatnonzero(phase == PHASES.index("hold"))
    h_hold0 = rec["height"][hold[0]] if len(hold) else rec["height"][-1]
    end = {"table_force": float(table[-1]), "height_gain": float(rec["height"][-1] - h_goal),
           "sink_during_hold": float(h_hold0 - rec["height"][-1]),
           "finger_forces": force[-1].tolist()}
    end["creep_speed"] = end["sink_during_hold"] / timing.hold if timing.hold > 0 else 0.0
    held = bool(table[-1] <= LIFT_TOL * w and end["height_gain"] >= 0.5 * timing.extra_lift)
    return {"lift_off": _first(frac[motion], table[motion] <= LIFT_TOL * w),
            "slip_onset": [_slip_onset(frac[motion], slip[motion, k], drive[motion, k] * dt[motion]) for k in range(2)],
            "slip_in_lift": [float(slip[phase == PHASES.index("lift"), k].sum()) for k in range(2)],
            "peak_force": float(np.linalg.norm(force[motion], axis=2).max()) if motion.any() else None,
            "max_friction_use": float(use[motion].max()) if motion.any() else None,
            "cone_onset": [_first(frac[motion], use[motion, k] >= CONE_USE) for k in range(2)],
            "lifted_and_held": held, "end": end}


def forces_at(rec: dict, fractions: np.ndarray, dim: int = 2) -> np.ndarray:
    """The engine's finger forces (k, 2, dim) at motion fractions (interpolated in the motion
    phase): in the x-y plane (``dim`` 2, the 2-D scenarios) or all three components."""
    motion = rec["phase"] == PHASES.index("motion")
    fr, f = rec["fraction"][motion], rec["finger_force"][motion][:, :, :dim]
    order = np.argsort(fr, kind="stable")
    fr, f = fr[order], f[order]
    return np.stack([[np.interp(fractions, fr, f[:, k, j]) for j in range(dim)] for k in range(2)],
                    axis=0).transpose(2, 0, 1)


def comparison(scene, rec: dict, prediction: dict, timing, settings: dict, engine: str, wall: float) -> dict:
    """The comparison JSON of one replay."""
    eng = engine_summary(scene, rec, timing)
    models = {}
    for name, p in prediction.items():
        if not isinstance(p, dict):
            continue
        entry = {k: p.get(k) for k in ("lift_off", "cone_exit", "narrow_cone_exit", "peak_force", "reason", "extra_lift",
                                       "valid_to", "stopped", "slide_onset") if k in p}
        if len(p["fraction"]):
            ours = p["finger_forces"]
            theirs = forces_at(rec, p["fraction"], scene.dim)
            diff = np.linalg.norm(theirs - ours, axis=2)
            entry["force_difference_max"] = float(diff.max())
            entry["force_difference_at_goal"] = float(diff[-1].max())
            entry["goal_forces"] = ours[-1].tolist()
            entry["engine_goal_forces"] = theirs[-1].tolist()
        models[name] = entry
    return {"engine": engine, "scenario": scene.name, "kind": scene.kind, "motion": scene.motion,
            "weight": scene.weight, "mu": scene.mu, "kappa": scene.kappa,
            "timing": {"speed": timing.speed, "settle": timing.settle, "extra_lift": timing.extra_lift,
                       "hold": timing.hold},
            "settings": settings, "wall_seconds": wall, "engine_result": eng, "prediction": models,
            "thresholds": {"lift_tol": LIFT_TOL, "slip_ratio": SLIP_RATIO}}


def figure(scene, rec: dict, prediction: dict, path, engine: str):
    """Finger forces, table force and slip along the motion: engine (solid) against ours (dashed)."""
    from ..viz import common  # noqa: F401  (selects the Agg backend)
    import matplotlib.pyplot as pyplot

    motion = rec["phase"] == PHASES.index("motion")
    fr = rec["fraction"][motion]
    fig, ax = pyplot.subplots(1, 3, figsize=(14, 4.2))
    colours = ("tab:blue", "tab:orange")
    styles = {"linear": "--", "exact": ":"}
    for k in range(2):
        ax[0].plot(fr, np.linalg.norm(rec["finger_force"][motion][:, k, :scene.dim], axis=1), color=colours[k],
                   label=f"{engine}, finger {k + 1}")
    for name, p in prediction.items():
        if isinstance(p, dict) and len(p["fraction"]):
            ax[0].plot(p["fraction"], np.linalg.norm(p["finger_forces"][:, 0], axis=1), styles.get(name, "-."),
                       color="k", label=f"fingerlift ({name}), finger 1")
            ax[1].plot(p["fraction"], p["table_force"], styles.get(name, "-."), color="k", label=f"fingerlift ({name})")
    ax[0].set(xlabel="motion fraction", ylabel="finger force |f| (N)", title="finger forces")
    ax[1].plot(fr, rec["table_force"][motion][:, 1], color="tab:green", label=engine)
    ax[1].set(xlabel="motion fraction", ylabel="table force (N)", title="table force")
    dt = np.gradient(rec["time"])
    drive = np.linalg.norm(np.gradient(rec["centres"], axis=0), axis=2) / dt[:, None]
    ratio = np.divide(rec["slip_speed"], drive, out=np.zeros_like(drive), where=drive > 0)[motion]
    for k in range(2):
        ax[2].plot(fr, ratio[:, k], color=colours[k], label=f"{engine}, finger {k + 1}")
    ax[2].axhline(SLIP_RATIO, color="grey", lw=0.8, label="slip threshold")
    for name, p in prediction.items():  # a solid's straight squeeze: our contacts' slide along the fingertips
        if isinstance(p, dict) and p.get("slip_ratio") is not None and len(p["slip_ratio"]):
            ax[2].plot(p["fraction"][1:], np.max(p["slip_ratio"], axis=1), styles.get(name, "-."), color="k",
                       label=f"fingerlift ({name}), larger of the two")
    for name, p in prediction.items():
        if isinstance(p, dict) and p.get("cone_exit") is not None:
            ax[2].axvline(p["cone_exit"], ls=styles.get(name, "-."), color="r", label=f"mu-cone exit ({name})")
    ax[2].set(xlabel="motion fraction", ylabel="slip speed / fingertip speed", title="fingertip slip",
              ylim=(0, max(1.2, float(np.nanmax(ratio)) * 1.05 if ratio.size else 1.2)))
    for a in ax:
        a.grid(alpha=0.3)
        a.legend(fontsize=7)
    fig.suptitle(f"{scene.name}, {scene.motion}: {engine} against fingerlift")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    pyplot.close(fig)
    return path

"""fingerlift's own prediction along a scene's motion, to set beside an engine replay.

For a ring, both mechanics models: the linear (paper's) reduced model, finger forces
f_i = R_i Psi (eq. 16) and support forces C2 Psi + J (eq. 19) with the deformed normals
n_i + L_i Psi (eq. 15), and the geometrically exact ring replayed by continuation
(:func:`fingerlift.hollow.exact.replay_exact`). For a solid, the replayed states of plan.json
(the event-driven stick/slip model of Section IV) for the planned path, and for the straight
motion only where its plan says it leaves the C-space.

A cone exit is where a finger force first leaves the *true* friction cone (half-angle atan mu),
which is where a rigid Coulomb contact would start to slip; the narrowed cone (atan kappa mu) is
the planner's margin, reported beside it.
"""

from __future__ import annotations

import math

import numpy as np

#: states per motion segment at which the prediction is evaluated
STATES_PER_SEGMENT = 40


def _first(fraction: np.ndarray, bad: np.ndarray):
    """The first fraction where ``bad`` holds (None when never)."""
    idx = np.flatnonzero(bad)
    return None if len(idx) == 0 else float(fraction[idx[0]])


def _model(fraction, forces, table, angles, mu, kappa, weight) -> dict:
    forces, angles = np.asarray(forces, float), np.asarray(angles, float)
    has = np.linalg.norm(forces, axis=2) > 1e-6 * weight
    true_out = (np.abs(angles) > math.atan(mu) + 1e-9) & has
    narrow_out = (np.abs(angles) > math.atan(kappa * mu) + 1e-9) & has
    table = np.asarray(table, float)
    lifted = table <= 1e-3 * weight
    return {"fraction": np.asarray(fraction, float), "finger_forces": forces, "table_force": table,
            "angles": angles, "cone_exit": _first(fraction, true_out.any(axis=1)),
            "narrow_cone_exit": _first(fraction, narrow_out.any(axis=1)),
            "lift_off": _first(fraction, lifted), "peak_force": float(np.linalg.norm(forces, axis=2).max())}


def predict(scene) -> dict:
    """{model name: prediction} along the scene's motion.

    Each prediction has ``fraction`` (k,), ``finger_forces`` (k, 2, 2) N on the object,
    ``table_force`` (k,) N, ``angles`` (k, 2) rad between force and inward normal,
    ``cone_exit`` and ``narrow_cone_exit`` (first fraction outside the mu cone and the
    narrowed cone, None when never), ``lift_off`` (first fraction with the table force under
    1e-3 of the weight, None when never) and ``peak_force`` (N).
    """
    if scene.kind == "hollow":
        return _predict_hollow(scene)
    return _predict_solid(scene)


def _along(states: np.ndarray, per_segment: int) -> np.ndarray:
    ts = np.linspace(0.0, 1.0, per_segment + 1)[1:]
    out = [states[0]]
    for a, b in zip(states[:-1], states[1:]):
        out += [(1 - t) * a + t * b for t in ts]
    return np.array(out)


def _predict_hollow(scene) -> dict:
    from ..hollow.cspace import HollowCSpace
    from ..hollow.exact import exact_grasp, replay_exact
    from ..fem.exact_ring import ExactSolveError

    sc = scene.scenario
    space = HollowCSpace.of(sc)
    psi = _along(scene.states, STATES_PER_SEGMENT)
    frac = scene.fraction_of(psi)
    out = {"linear": _model(frac, space.finger_forces(psi), space.support_forces(psi).sum(axis=1),
                            space.angles(psi), scene.mu, scene.kappa, space.weight)}
    t_exit = scene.plan["straight"].get("t_exit")
    if scene.motion == "straight" and t_exit is not None:  # the exact root of the segment test (eq. 18)
        out["linear"]["narrow_cone_exit"] = float(t_exit)
    try:
        run = replay_exact(exact_grasp(sc.build_object(), space), space, scene.states, STATES_PER_SEGMENT + 1)
    except ExactSolveError as exc:
        out["exact_error"] = str(exc)
        return out
    states = [run["grasp"].rest_state()] + run["states"]
    f = np.array([s.finger_forces for s in states])
    a = np.array([s.normals for s in states])
    ang = np.arctan2(f[..., 0] * a[..., 1] - f[..., 1] * a[..., 0], (f * a).sum(axis=2))
    table = np.array([s.support_forces.sum() for s in states])
    out["exact"] = _model(scene.fraction_of(np.array([s.psi for s in states])), f, table, ang,
                          scene.mu, scene.kappa, space.weight)
    out["exact"]["extra_lift"] = run["extra_lift"]
    return out


def _predict_solid(scene) -> dict:
    plan = scene.plan
    weight = plan["weight"]
    if scene.motion == "path":
        states = plan["states"]
        phi = np.array([s["phi"] for s in states])
        f = np.array([s["finger_forces"] for s in states])
        agg = np.array([s["aggregate_forces"] for s in states])  # (t, n) per fingertip
        ang = np.arctan2(agg[..., 0], agg[..., 1])
        table = np.array([float(np.sum(np.asarray(s["forces"])[s["table_contacts"], 1])) if s["table_contacts"] else 0.0
                          for s in states])
        return {"linear": _model(scene.fraction_of(phi), f, table, ang, scene.mu, scene.kappa, weight)}
    first = plan["straight"].get("first_violation")
    goal = np.asarray(plan["goal"], float)
    exit_ = None if first is None else float(np.linalg.norm(first) / max(np.linalg.norm(goal), 1e-300))
    return {"linear": {"fraction": np.zeros(0), "finger_forces": np.zeros((0, 2, 2)), "table_force": np.zeros(0),
                       "angles": np.zeros((0, 2)), "cone_exit": None, "narrow_cone_exit": exit_,
                       "lift_off": None, "peak_force": None, "reason": plan["straight"].get("reason")}}

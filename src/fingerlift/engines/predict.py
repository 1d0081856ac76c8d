"""fingerlift's own prediction along a scene's motion, to set beside an engine replay.

For a ring, both mechanics models: the linear (paper's) reduced model, finger forces
f_i = R_i Psi (eq. 16) and support forces C2 Psi + J (eq. 19) with the deformed normals
n_i + L_i Psi (eq. 15), and the geometrically exact ring replayed by continuation
(:func:`fingerlift.hollow.exact.replay_exact`). For a solid, the event-driven stick/slip model
of Section IV: the replayed states of plan.json for the planned path, and for the straight
squeeze the same model simulated along the straight line under the true friction cone (no
kappa: contacts slip where Coulomb says, :func:`fingerlift.solid.events.simulate`), which is what
the engines do. For a 3-D object, the replayed states of plan.json (the path only).

A cone exit is where a finger force first leaves the *true* friction cone (half-angle atan mu),
which is where a rigid Coulomb contact would start to slip: for rings where the finger force's
angle to the normal exceeds atan mu, for solids (whose fingertips touch at several nodes) where
a node touching a fingertip first slips in the stick/slip model. The narrowed cone (atan kappa
mu) is the planner's margin, reported beside it.
"""

from __future__ import annotations

import math

import numpy as np

from .compare import SLIP_RATIO

#: states per motion segment at which the prediction is evaluated
STATES_PER_SEGMENT = 40


def _first(fraction: np.ndarray, bad: np.ndarray):
    """The first fraction where ``bad`` holds (None when never)."""
    idx = np.flatnonzero(bad)
    return None if len(idx) == 0 else float(fraction[idx[0]])


def _model(fraction, forces, table, angles, mu, kappa, weight, slipping=None) -> dict:
    """One model's prediction; ``slipping`` (k,) bool: a fingertip contact slips (solids), which
    then decides the cone exit instead of the force angles."""
    forces, angles = np.asarray(forces, float), np.asarray(angles, float)
    has = np.linalg.norm(forces, axis=2) > 1e-6 * weight
    true_out = ((np.abs(angles) > math.atan(mu) + 1e-9) & has).any(axis=1)
    if slipping is not None:
        true_out = np.asarray(slipping, bool)
    narrow_out = (np.abs(angles) > math.atan(kappa * mu) + 1e-9) & has
    table = np.asarray(table, float)
    lifted = table <= 1e-3 * weight
    return {"fraction": np.asarray(fraction, float), "finger_forces": forces, "table_force": table,
            "angles": angles, "cone_exit": _first(fraction, true_out),
            "narrow_cone_exit": _first(fraction, narrow_out.any(axis=1)),
            "lift_off": _first(fraction, lifted), "peak_force": float(np.linalg.norm(forces, axis=2).max())}


def predict(scene) -> dict:
    """{model name: prediction} along the scene's motion.

    Each prediction has ``fraction`` (k,), ``finger_forces`` (k, 2, 2) N on the object
    ((k, 2, 3) for 3-D objects), ``table_force`` (k,) N, ``angles`` (k, 2) rad between force
    and inward normal, ``cone_exit`` and ``narrow_cone_exit`` (first fraction outside the mu
    cone, for solids the first with a slipping fingertip contact, and the narrowed cone, None
    when never), ``lift_off`` (first fraction with the table force under 1e-3 of the weight,
    None when never) and ``peak_force`` (N). A solid's straight squeeze adds ``slip_ratio``
    (k - 1, 2: each fingertip's contacts' slide along it over its travel between successive
    states), ``slide_onset`` (per fingertip the first fraction where that exceeds
    :data:`~fingerlift.engines.compare.SLIP_RATIO`), ``valid_to`` and ``stopped`` (how far the
    simulation went, and why it stopped there).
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


def _finger_slips(state: dict) -> bool:
    """Whether a node touching a fingertip slips in a plan.json state."""
    touching = set().union(*[set(c) for c in state["finger_contacts"]])
    segments = [c.get("slipping", False) for finger in state.get("segment_contacts") or [] for c in finger]
    return bool(touching & set(state["slipping"])) or any(segments)


def _predict_solid(scene) -> dict:
    plan = scene.plan
    weight = float(plan.get("weight") or scene.weight)
    if scene.kind == "solid3d":
        return _predict_solid3d(scene, weight)
    if scene.motion == "path":
        states = plan["states"]
        phi = np.array([s["phi"] for s in states])
        f = np.array([s["finger_forces"] for s in states])
        agg = np.array([s["aggregate_forces"] for s in states])  # (t, n) per fingertip
        ang = np.arctan2(agg[..., 0], agg[..., 1])
        table = np.array([float(np.sum(np.asarray(s["forces"])[s["table_contacts"], 1])) if s["table_contacts"] else 0.0
                          for s in states])
        slips = [_finger_slips(s) for s in states]
        return {"linear": _model(scene.fraction_of(phi), f, table, ang, scene.mu, scene.kappa, weight, slips)}
    return {"linear": _straight_solid(scene, weight)}


def _straight_solid(scene, weight: float) -> dict:
    """The straight squeeze rest -> goal in the stick/slip model under the true cone (Coulomb).

    The simulation may stop before the goal (the contact modes cycle, a fingertip reaches the
    table): ``valid_to`` is the fraction it reached, ``stopped`` why.
    """
    from ..solid.contact import SLIP, aggregate_forces
    from ..solid.events import simulate
    from ..solid.space import SolidSpace

    plan = scene.plan
    space = SolidSpace.of(scene.scenario)
    goal = np.asarray(plan["goal"], float)
    seg = simulate(space.model, space.start, space.centres(goal), kappa=None)
    lams = np.linspace(0.0, seg.t, STATES_PER_SEGMENT + 1)
    states = [seg.state_at(lam) for lam in lams]
    f = np.array([[st.finger_force(j) for j in range(2)] for st in states])
    agg = np.array([aggregate_forces(space.model, st) for st in states])
    ang = np.arctan2(agg[..., 0], agg[..., 1])
    table = np.array([float(st.force[st.table_nodes, 1].sum()) for st in states])
    slips = [bool(np.isin(st.slipping, np.concatenate([st.nodes_of(j) for j in range(2)])).any()
                  or (st.seg_mode == SLIP).any()) for st in states]
    out = _model(lams, f, table, ang, scene.mu, scene.kappa, weight, slips)
    ratio = _slip_ratio(space, states)
    out["slip_ratio"] = ratio
    out["slide_onset"] = [_first(lams[1:], ratio[:, j] > SLIP_RATIO) for j in range(2)]
    first = plan["straight"].get("first_violation")
    out["narrow_cone_exit"] = None if first is None else float(np.linalg.norm(first) / max(np.linalg.norm(goal), 1e-300))
    out.update(valid_to=float(seg.t), stopped=seg.violation, reason=plan["straight"].get("reason"))
    return out


def _slip_ratio(space, states) -> np.ndarray:
    """(k - 1, 2): each fingertip's contacts' mean slide along the fingertip between successive
    states (the change of their offset from the centre along the tangent) over the fingertip's
    own travel; 0 where it touches nothing."""
    ref = np.asarray(space.obj.nodes[:space.model.nb], float)
    out = np.zeros((len(states) - 1, 2))
    for i, (a, b) in enumerate(zip(states[:-1], states[1:])):
        xa, xb = ref + a.u, ref + b.u
        for j in range(2):
            nodes = np.intersect1d(a.nodes_of(j), b.nodes_of(j))
            travel = float(np.linalg.norm(b.centres[j] - a.centres[j]))
            if not len(nodes) or travel <= 0:
                continue
            ra, rb = xa[nodes] - a.centres[j], xb[nodes] - b.centres[j]
            n = rb / np.linalg.norm(rb, axis=1, keepdims=True)
            t = np.column_stack([-n[:, 1], n[:, 0]])
            out[i, j] = abs(float(np.mean(np.sum((rb - ra) * t, axis=1)))) / travel
    return out


def _predict_solid3d(scene, weight: float) -> dict:
    """A 3-D plan's replayed states (the path only: its straight squeeze has the planner's verdict)."""
    plan = scene.plan
    if scene.motion != "path" or not plan.get("states"):
        return {"linear": {"fraction": np.zeros(0), "finger_forces": np.zeros((0, 2, 3)), "table_force": np.zeros(0),
                           "angles": np.zeros((0, 2)), "cone_exit": None, "narrow_cone_exit": None, "lift_off": None,
                           "peak_force": None, "reason": (plan.get("straight") or {}).get("reason")}}
    states = plan["states"]
    psi = np.array([s["psi"] for s in states], float)
    nodes = np.asarray(scene.scenario.build_object().nodes, float)
    f = np.zeros((len(states), 2, 3))
    ang = np.zeros((len(states), 2))
    for i, s in enumerate(states):
        forces = np.asarray(s["forces"], float)
        x = nodes + np.asarray(s["displacement"], float)
        centres = scene.finger_start + psi[i].reshape(2, 3)
        for j, contact in enumerate(s["finger_contacts"]):
            if not len(contact):
                continue
            fj = forces[contact].sum(axis=0)
            f[i, j] = fj
            w = np.linalg.norm(forces[contact], axis=1)
            where = (w[:, None] * x[contact]).sum(axis=0) / max(w.sum(), 1e-300) if w.sum() > 0 else x[contact].mean(axis=0)
            n = where - centres[j]  # the object's inward normal at the patch: from the fingertip's centre
            n /= max(np.linalg.norm(n), 1e-300)
            ang[i, j] = math.atan2(np.linalg.norm(fj - (fj @ n) * n), fj @ n)
    table = np.array([float(np.asarray(s["forces"], float)[s["table_contacts"], 1].sum()) if s["table_contacts"] else 0.0
                      for s in states])
    slips = [_finger_slips(s) for s in states]
    return {"linear": _model(scene.fraction_of(psi), f, table, ang, scene.mu, scene.kappa, weight, slips)}

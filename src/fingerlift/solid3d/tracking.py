"""The contact state along a finger motion, and the start: fingertips touching the resting object.

Section IV-A of the paper follows the contact configuration along every finger motion ("the
event driven algorithm"); in 3-D a slipping point's direction turns continuously, so instead
of events the motion is followed by adaptive steps with error control. Each step is the
implicit (backward Euler) step of :func:`fingerlift.solid3d.contact.solve_step`, exact for its
end state; its error is estimated by step doubling (one step of length h against two of h / 2),
and a step is accepted when the two differ in every contact force of the object (its nodal
forces) by at most ``tol`` times the force scale max(W, largest finger force). The finer of the
two is kept; the step then grows by at most 2, or shrinks until it passes.

The fingertip centres are driven by psi = (finger 1 x, y, z, finger 2 x, y, z) (m), their
displacement from the start: c(psi) = c0 + psi.reshape(2, 3).
"""

from __future__ import annotations

import numpy as np

from .contact import TABLE, ContactModel, State3D, finger_candidates, solve_step
from .model import ContactError

#: Default step-doubling tolerance (relative to the force scale).
STEP_TOL = 2e-3
#: Largest motion of a fingertip centre in one step (fingertip radii).
MAX_STEP_RADIUS = 0.1
MAX_STEPS = 2000


def rest_state(model: ContactModel) -> State3D:
    """The object resting on the frictionless table under gravity, fingertips absent (their
    centres are placed far away). The horizontal translations and the turn about the vertical
    are held at zero."""
    comp = model.comp
    far = np.tile([0.0, 1e3 * comp.size, 0.0], (len(model.tips), 1)) + np.arange(len(model.tips))[:, None] * 10 * comp.size
    zero = State3D(far, np.zeros((comp.n, 3)), np.zeros(6), np.zeros(0, np.int64), np.zeros((0, 3), np.int64),
                   np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0, np.int64))
    return solve_step(model, zero, far)


def surface_normals(model: ContactModel, u: np.ndarray) -> np.ndarray:
    """Area-weighted outward unit normals (n, 3) of the deformed surface at its nodes (zero off it)."""
    P = model.comp.nodes + u
    T = model.comp.surface
    nrm = np.cross(P[T[:, 1]] - P[T[:, 0]], P[T[:, 2]] - P[T[:, 0]])
    out = np.zeros_like(P)
    for s in range(3):
        np.add.at(out, T[:, s], nrm)
    ln = np.linalg.norm(out, axis=1, keepdims=True)
    return np.divide(out, ln, out=np.zeros_like(out), where=ln > 0)


def touching_start(model: ContactModel, rest: State3D, nodes) -> State3D:
    """The start: the resting object, each fingertip tangent to it at a surface node, no force.

    Fingertip j's centre is at the node plus R times the deformed outward normal there (for a
    cylinder, the normal's component across its axis).

    Raises
    ------
    ContactError
        A fingertip would cut into the object, the table or the other fingertip.
    """
    nrm = surface_normals(model, rest.u)
    P = model.comp.nodes + rest.u
    centres = np.zeros((len(model.tips), 3))
    for j, (tip, i) in enumerate(zip(model.tips, nodes)):
        n = nrm[int(i)]
        if tip.axis is not None:
            a = np.asarray(tip.axis)
            n = n - (n @ a) * a
        if np.linalg.norm(n) == 0:
            raise ContactError(f"finger {j + 1}: node {int(i)} is not on the surface")
        centres[j] = P[int(i)] + tip.radius * n / np.linalg.norm(n)
        _, _, _, gap = finger_candidates(model, j, centres[j], P, 0.0)
        if len(gap) and gap.min() < -1e-6 * model.size:
            raise ContactError(f"fingertip {j + 1} (radius {tip.radius:g} m) cuts into the object")
        if centres[j, 1] < tip.radius and tip.axis is None:
            raise ContactError(f"fingertip {j + 1} (radius {tip.radius:g} m) would cut into the table")
    if len(centres) == 2 and model.tips[0].axis is None and \
            np.linalg.norm(centres[0] - centres[1]) < model.tips[0].radius + model.tips[1].radius:
        raise ContactError("the two fingertips overlap each other")
    return State3D(centres, rest.u, rest.a, rest.finger, rest.nodes, rest.weights, rest.force, rest.mode, rest.keys)


def _difference(model: ContactModel, a: State3D, b: State3D) -> float:
    scale = max(model.weight, *(np.linalg.norm(s.finger_force(j)) for s in (a, b) for j in range(len(model.tips))))
    return float(np.abs(a.nodal_forces - b.nodal_forces).max()) / scale


def track(model: ContactModel, start: State3D, c0: np.ndarray, psi_a, psi_b, tol: float = STEP_TOL,
          h0: float | None = None, fixed: int | None = None) -> list[State3D]:
    """The states along the straight finger motion from psi_a to psi_b, starting from ``start``
    (the state at psi_a).

    Parameters
    ----------
    c0 : (nf, 3) ndarray
        Fingertip centres at psi = 0 (m).
    psi_a, psi_b : (3 nf,) array_like
        Start and end of the motion (m).
    tol : float
        Step-doubling tolerance (relative to the force scale).
    fixed : int, optional
        Take this many equal steps instead (no error control): the fine-step reference.

    Returns
    -------
    list of State3D, the start first, the state at psi_b last; each state's ``psi`` is in
    :func:`psi_of`.
    """
    c0 = np.asarray(c0, float)
    pa, pb = np.asarray(psi_a, float), np.asarray(psi_b, float)
    nf = len(c0)
    motion = float(np.linalg.norm((pb - pa).reshape(nf, 3), axis=1).max())
    R = min(t.radius for t in model.tips)
    at = lambda lam: c0 + (pa + lam * (pb - pa)).reshape(nf, 3)  # noqa: E731
    states = [start]
    if motion == 0:
        return states
    if fixed:
        for i in range(1, fixed + 1):
            states.append(solve_step(model, states[-1], at(i / fixed)))
        return states
    hmax = min(1.0, MAX_STEP_RADIUS * R / motion)
    h = min(hmax, h0 or hmax)
    lam = 0.0
    for _ in range(MAX_STEPS):
        if lam >= 1.0:
            return states
        h = min(h, 1.0 - lam)
        st = states[-1]
        try:
            full = solve_step(model, st, at(lam + h))
            half = solve_step(model, st, at(lam + h / 2))
            two = solve_step(model, half, at(lam + h))
            err = _difference(model, full, two)
        except ContactError:
            if h < 1e-6:
                raise
            h /= 4
            continue
        if err <= tol or h < 1e-6:
            states += [half, two]
            lam += h
            h = min(hmax, h * min(2.0, 0.9 * np.sqrt(tol / max(err, 1e-300))))
        else:
            h *= max(0.2, 0.9 * np.sqrt(tol / err))
    raise ContactError("too many steps along the motion")


def psi_of(state: State3D, c0: np.ndarray) -> np.ndarray:
    """The finger displacement psi (3 nf,) of a state (m)."""
    return (state.centres - np.asarray(c0)).ravel()


def lifted(state: State3D) -> bool:
    """No table contact left."""
    return not np.any(state.finger == TABLE)

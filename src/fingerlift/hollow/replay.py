"""Quasi-static replay of a planned path on a hollow object.

Each replayed state is a direct constrained solve of the full FEM system, K u = G + F with
the finger nodes at their prescribed positions and, until lift-off, the supports on the
table (:func:`~fingerlift.fem.mechanics.solve_constrained`). It does not use the reduced matrices
of :class:`~fingerlift.hollow.cspace.HollowCSpace`, so comparing the two checks both. After the goal
the supports are released and the fingers lift the object while it hangs in them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..fem.mechanics import solve_constrained
from ..geometry import ROT90
from .cspace import HollowCSpace, cross2


@dataclass
class ReplayState:
    """One replayed state.

    Attributes
    ----------
    psi : (4,) ndarray
        Finger displacement from rest (m).
    phase : str
        ``"path"`` (supports on the table) or ``"hang"`` (lifted, supports free).
    segment : int
        Path segment the state lies on (-1 while hanging).
    shape : (n, 2) ndarray
        Deformed node positions (m).
    finger_forces : (2, 2) ndarray
        Forces of the fingers on the object (N).
    support_forces : (2,) ndarray
        Upward table forces (N); zero while hanging.
    normals : (2, 2) ndarray
        Unit inward normals at the fingers from the deformed neighbours.
    angles : (2,) ndarray
        Angle between each finger force and its normal (rad).
    margins : (2,) ndarray
        Angle to the edge of the narrowed cone, atan(kappa mu) - |angle| (rad).
    work : float
        Work done by the fingers since rest (J), integrated along the path.
    residual : float
        Equilibrium residual |K u - G - F| / weight.
    """

    psi: np.ndarray
    phase: str
    segment: int
    shape: np.ndarray
    finger_forces: np.ndarray
    support_forces: np.ndarray
    normals: np.ndarray
    angles: np.ndarray
    margins: np.ndarray
    work: float
    residual: float
    table_forces: np.ndarray | None = None  # (n,) N, every node's table force ([mechanics] table = "nodes")


@dataclass
class Replay:
    """The replayed states and how well they agree with the reduced model.

    Attributes
    ----------
    states : list of ReplayState
    force_mismatch : float
        Largest difference between direct and reduced-model forces, over the weight.
    min_margin : float
        Smallest cone margin along the path (rad); negative means a force left its cone.
    min_support_force : float
        Smallest support force before lift-off, over the weight.
    max_penetration : float
        Deepest any node sinks below the table (m) while the supports hold it. The hollow
        model (as the paper's) has the table touch the ring only at its two supports, so
        other nodes may sag through it; this reports by how much.
    """

    states: list
    force_mismatch: float
    min_margin: float
    min_support_force: float
    max_penetration: float

    @property
    def path_states(self) -> list:
        return [s for s in self.states if s.phase == "path"]


def _solve(K, G, space: HollowCSpace, psi: np.ndarray, hold_supports: bool):
    f1, f2 = space.fingers
    dofs = [2 * f1, 2 * f1 + 1, 2 * f2, 2 * f2 + 1]
    u_rest = space.rest_displacement.ravel()
    values = list(u_rest[dofs] + psi)
    if hold_supports:
        s1, s2 = space.supports
        dofs += [2 * s1 + 1, 2 * s2 + 1]
        values += [0.0, 0.0]
    u, F = solve_constrained(K, G, dofs, values)
    full = np.zeros_like(G)
    full[dofs] = F
    residual = float(np.linalg.norm(K @ u - G - full)) / space.weight
    sup = F[4:6] if hold_supports else np.zeros(2)
    return u.reshape(-1, 2), F[:4].reshape(2, 2), sup, residual


#: a finger force below this fraction of the weight is zero (round-off): it has no cone angle
ZERO_FORCE = 1e-9
#: a replay of at least this many states reports its progress
PROGRESS_STATES = 1000


def _samples(path: np.ndarray, states_per_segment: int, hang: float, hang_states: int) -> list:
    """(segment, Psi, phase) of every replayed state: each segment's states, then the hang."""
    samples = []
    for seg in range(len(path) - 1):
        ts = np.linspace(0.0, 1.0, states_per_segment)
        for t in ts if seg == 0 else ts[1:]:
            samples.append((seg, (1 - t) * path[seg] + t * path[seg + 1], "path"))
    lift = np.array([0.0, 1.0, 0.0, 1.0])
    for h in np.linspace(0, hang, hang_states + 1)[1:]:
        samples.append((-1, path[-1] + h * lift, "hang"))
    return samples


def _normals_angles(fingers, shape: np.ndarray, ff: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit inward normals at the fingers from the deformed neighbours, and each force's angle to its normal."""
    n = len(shape)
    normals = np.array([ROT90 @ (shape[(i + 1) % n] - shape[(i - 1) % n]) for i in fingers])
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    return normals, np.arctan2(cross2(ff, normals), np.einsum("ki,ki->k", ff, normals))


def replay(obj, space: HollowCSpace, path: np.ndarray, states_per_segment: int = 20,
           hang: float = 0.01, hang_states: int = 5, progress=None) -> Replay:
    """Execute ``path`` (k, 4) quasi-statically, then lift by ``hang`` metres.

    Parameters
    ----------
    obj : RingObject
    space : HollowCSpace
    path : (k, 4) ndarray
        Path vertices, Psi = 0 first, the goal last.
    states_per_segment : int
        States per segment, both ends included.
    hang : float
        Lift (m) along +y of both fingers after the goal.
    hang_states : int
        States while hanging.
    progress : callable, optional
        Called with a status string at every tenth of the states (when there are at least
        :data:`PROGRESS_STATES`).

    Notes
    -----
    Each state's finger angles and cone margins are NaN for a finger whose force is below
    :data:`ZERO_FORCE` times the weight (the resting state): a zero force has no direction.
    """
    K, G = obj.stiffness(), obj.gravity()
    nodes = obj.nodes
    n = len(nodes)
    states = []
    work = 0.0
    prev = None
    mismatch = 0.0
    samples = _samples(path, states_per_segment, hang, hang_states)
    tick = max(len(samples) // 10, 1) if progress is not None and len(samples) >= PROGRESS_STATES else 0
    for k, (seg, psi, phase) in enumerate(samples):
        if tick and k % tick == 0 and k:
            progress(f"replaying: {k:,} of {len(samples):,} states")
        u, ff, sf, res = _solve(K, G, space, psi, hold_supports=(phase == "path"))
        shape = nodes + u
        if prev is not None:  # trapezoid rule: exact, forces are linear along a segment
            work += 0.5 * float(np.sum((prev[1] + ff) * (psi - prev[0]).reshape(2, 2)))
        prev = (psi, ff)
        normals, angles = _normals_angles(space.fingers, shape, ff)
        # a force of round-off size has no direction: no angle, no margin (NaN)
        angles[np.linalg.norm(ff, axis=1) <= ZERO_FORCE * space.weight] = np.nan
        if phase == "path":
            mismatch = max(mismatch, float(np.abs(ff - space.finger_forces(psi)).max()),
                           float(np.abs(sf - space.support_forces(psi)).max()))
        states.append(ReplayState(psi, phase, seg, shape, ff, sf, normals, angles,
                                  np.arctan(space.k) - np.abs(angles), work, res))
    path_states = [s for s in states if s.phase == "path"]
    return Replay(
        states=states,
        force_mismatch=mismatch / space.weight,
        min_margin=float(min(np.nanmin(s.margins) for s in path_states if not np.isnan(s.margins).all())
                         ) if len(path_states) > 1 else float("nan"),
        min_support_force=float(min(s.support_forces.min() for s in path_states)) / space.weight,
        max_penetration=float(max(0.0, -min(s.shape[:, 1].min() for s in path_states))),
    )


def replay_table(obj, space: HollowCSpace, table, path: np.ndarray, states_per_segment: int = 20,
                 hang: float = 0.01, hang_states: int = 5) -> Replay:
    """:func:`replay` with every node a unilateral table contact (``[mechanics] table = "nodes"``).

    Each state's contact set comes from ``table`` (a :class:`~fingerlift.hollow.table.TableSpace`);
    the state itself is a direct constrained solve of the full system with the fingers at their
    positions and the contact nodes on the table (:func:`~fingerlift.fem.mechanics.solve_constrained`),
    so the reduced model's forces are checked against it, and the solve's own table forces and
    every node's height are what ``min_support_force`` (the smallest table force of any node,
    over the weight) and ``max_penetration`` report. ``support_forces`` are the table forces at
    the space's two supports (for the figures).
    """
    K, G = obj.stiffness(), obj.gravity()
    nodes = obj.nodes
    n = len(nodes)
    f1, f2 = space.fingers
    u_rest = table.rest.displacement.ravel()
    fdofs = [2 * f1, 2 * f1 + 1, 2 * f2, 2 * f2 + 1]
    samples = _samples(path, states_per_segment, hang, hang_states)
    states, work, prev, mismatch = [], 0.0, None, 0.0
    low_force, depth = np.inf, 0.0
    for seg, psi, phase in samples:
        st = table.state(psi)
        on = st.contacts
        dofs = fdofs + [2 * int(i) + 1 for i in on]
        values = list(u_rest[fdofs] + psi) + [-float(nodes[i, 1]) for i in on]
        u, F = solve_constrained(K, G, dofs, values)
        full = np.zeros_like(G)
        full[dofs] = F
        residual = float(np.linalg.norm(K @ u - G - full)) / space.weight
        ff = F[:4].reshape(2, 2)
        lam = np.zeros(n)
        lam[on] = F[4:]
        shape = nodes + u.reshape(-1, 2)
        mismatch = max(mismatch, float(np.abs(ff - st.finger_forces).max()), float(np.abs(lam - st.table_forces).max()))
        low_force = min(low_force, float(lam.min()))
        depth = max(depth, -float(shape[:, 1].min()))
        if prev is not None:
            work += 0.5 * float(np.sum((prev[1] + ff) * (psi - prev[0]).reshape(2, 2)))
        prev = (psi, ff)
        normals, angles = _normals_angles(space.fingers, shape, ff)
        angles[np.linalg.norm(ff, axis=1) <= ZERO_FORCE * space.weight] = np.nan
        states.append(ReplayState(psi, phase, seg, shape, ff, lam[list(space.supports)], normals, angles,
                                  np.arctan(space.k) - np.abs(angles), work, residual, lam))
    path_states = [s for s in states if s.phase == "path"]
    return Replay(
        states=states,
        force_mismatch=mismatch / space.weight,
        min_margin=float(min(np.nanmin(s.margins) for s in path_states if not np.isnan(s.margins).all())
                         ) if len(path_states) > 1 else float("nan"),
        min_support_force=low_force / space.weight,
        max_penetration=max(0.0, depth),
    )

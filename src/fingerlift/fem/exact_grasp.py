"""The geometrically exact ring (:class:`~fingerlift.fem.exact_ring.ExactRing`) held by two fingers
at prescribed positions on unilateral, frictionless table supports: the equilibria along the
fingers' motion with the supports' active set (:class:`ExactGrasp`), the tangent of that path,
the object hanging from the fingers, and the grasp with every node but the fingers a table
contact (:func:`exact_table_grasp`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import ExactSolveError
from ..geometry import ROT90
from .exact_rest import PULL_RTOL, STABLE_RTOL, ExactRest
from .exact_ring import FORCE_RTOL, ExactRing

#: A released support below the table by more than this fraction of the size is put back.
GAP_RTOL = 1e-11


@dataclass(frozen=True, eq=False)
class ExactState:
    """An equilibrium of the exact ring with both finger nodes prescribed.

    Attributes
    ----------
    psi : (4,) ndarray
        Finger displacement from the exact rest state (m), (f1x, f1y, f2x, f2y).
    displacement : (n, 2) ndarray
        Nodal displacements from the reference (m).
    positions : (n, 2) ndarray
        Deformed node positions (m).
    finger_forces : (2, 2) ndarray
        External forces of the fingers on the object (N).
    support_forces : (2,) ndarray
        Upward table forces (N), >= 0; zero at a released support.
    active : (2,) bool ndarray
        Which supports touch the table.
    normals : (2, 2) ndarray
        Inward normals at the finger nodes (m, unnormalized), eq. (15)'s definition in the
        current configuration.
    info : dict
        ``newton`` iterations, continuation ``steps``, active-set ``rounds``, ``residual`` (N).
    """

    psi: np.ndarray
    displacement: np.ndarray
    positions: np.ndarray
    finger_forces: np.ndarray
    support_forces: np.ndarray
    active: np.ndarray
    normals: np.ndarray
    info: dict

    @property
    def lifted(self) -> bool:
        """Both supports released: the fingers carry the object."""
        return not bool(self.active.any())


class ExactGrasp:
    """The exact ring held by two fingers at prescribed positions, on two unilateral supports.

    Parameters
    ----------
    ring : ExactRing
    rest : ExactRest
        Its rest state (the origin of Psi).
    fingers, supports : pairs of int
        Node indices (``supports``: every table contact node, see :func:`exact_table_grasp`).
    rest_active : bool array, optional
        Which supports touch at rest (default: both).
    """

    def __init__(self, ring: ExactRing, rest: ExactRest, fingers, supports, rest_active=None):
        self.ring, self.rest = ring, rest
        self.fingers = tuple(int(f) for f in fingers)
        self.supports = tuple(int(s) for s in supports)
        f1, f2 = self.fingers
        self._fdofs = np.array([2 * f1, 2 * f1 + 1, 2 * f2, 2 * f2 + 1])
        self._sdofs = np.array([2 * s + 1 for s in self.supports])
        self._floor = -ring.nodes[list(self.supports), 1]  # support displacements that put them on y = 0
        self.base = rest.displacement.ravel()[self._fdofs].copy()  # finger displacements at rest (m)
        # which of the supports touch at rest (both of the paper's two; exact_table_grasp: its patch)
        self._rest_active = np.array([True, True]) if rest_active is None else np.asarray(rest_active, bool).copy()
        self._held_cache: dict = {}

    def _held(self, active: np.ndarray):
        """The held dofs with the supports ``active`` on the table: the fingers' four, then the
        active supports' (the order of the reactions), that order sorted, and its inverse
        (once per contact set)."""
        key = active.tobytes()
        hit = self._held_cache.get(key)
        if hit is None:
            fixed = np.concatenate([self._fdofs, self._sdofs[active]]).astype(np.intp)
            order = np.argsort(fixed)
            back = np.empty_like(order)
            back[order] = np.arange(len(order))
            hit = (fixed, order, fixed[order], back)
            if len(self._held_cache) > 256:
                self._held_cache.clear()
            self._held_cache[key] = hit
        return hit

    def rest_state(self) -> ExactState:
        """The rest state as a grasp state (Psi = 0, zero finger forces)."""
        u = self.rest.displacement
        return ExactState(np.zeros(4), u, self.rest.positions, np.zeros((2, 2)), self.rest.support_forces.copy(),
                          self._rest_active.copy(), self.ring.normals(u, self.fingers),
                          {"newton": 0, "steps": 0, "rounds": 0, "residual": 0.0})

    def solve(self, psi, start: ExactState | None = None, *, max_rounds: int = 8) -> ExactState:
        """The equilibrium at finger positions rest + ``psi`` (m), by continuation from ``start``
        (a previous state along the path; the rest state by default).

        The supports are unilateral: an active-set loop releases a support that would pull
        (reaction below -PULL_RTOL W) and puts back a released one that sinks below the table;
        each round is a continuation from ``start`` with the round's active set. With both
        released the object hangs from the fingers (which hold all three rigid modes).

        Raises
        ------
        ExactSolveError
            Newton failed, or the active set did not settle in ``max_rounds`` rounds.
        """
        ring, psi = self.ring, np.asarray(psi, float)
        start = self.rest_state() if start is None else start
        u0 = start.displacement.ravel()
        active = start.active.copy()
        W, size = ring.weight, ring.size
        total = {"newton": 0, "steps": 0}
        if len(active) > 2:  # every node on the table: a patch may need a round per node it gains or loses
            max_rounds = max(max_rounds, len(active))
        for rounds in range(1, max_rounds + 1):
            _, order, fs, back = self._held(active)
            values = np.concatenate([self.base + psi, self._floor[active]])
            # ring.equilibrium(u0, fixed, values) with the sorting kept per contact set
            u, R, info = ring.equilibrium_sorted(u0, fs, values[order], ring.load, ring.load, FORCE_RTOL, 40, 12, 2000)
            R = R[back]
            total["newton"] += info["newton"]
            total["steps"] += info["steps"]
            lam = np.zeros(len(active))
            lam[active] = R[4:]
            gap = u[self._sdofs] - self._floor  # height of each support above the table (m)
            pulling = active & (lam < -PULL_RTOL * W)
            sinking = ~active & (gap < -GAP_RTOL * size)
            if not pulling.any() and not sinking.any():
                disp = u.reshape(-1, 2)
                total.update(rounds=rounds, residual=info["residual"])
                return ExactState(psi.copy(), disp, ring.nodes + disp, R[:4].reshape(2, 2), np.where(active, lam, 0.0),
                                  active, ring.normals(u, self.fingers), total)
            active = (active & ~pulling) | sinking
        raise ExactSolveError(f"the support contact set did not settle in {max_rounds} rounds at Psi = {psi.tolist()}")

    def rates(self, state: ExactState, dpsi) -> dict:
        """How ``state`` changes when the fingers move at rate ``dpsi`` (4,), its contact set held:
        the tangent of the equilibrium path (:meth:`~fingerlift.fem.exact_ring.ExactRing.rate`).

        Returns
        -------
        dict with ``displacement`` ((n, 2), m per unit), ``finger_forces`` ((2, 2), N per unit),
        ``support_forces`` ((2,), N per unit; zero at a released support) and ``normals``
        ((2, 2), m per unit: the rate of eq. (15)'s unnormalized inward normals).
        """
        ring, active = self.ring, np.asarray(state.active, bool)
        _, order, fs, back = self._held(active)
        dvalues = np.concatenate([np.asarray(dpsi, float), np.zeros(int(active.sum()))])
        du, dR = ring.rate_sorted(state.displacement, fs, dvalues[order])  # ring.rate, sorted per contact set
        dR = dR[back]
        dlam = np.zeros(len(active))
        dlam[active] = dR[4:]
        f = np.asarray(self.fingers)
        d = du.reshape(-1, 2)
        n = ring.n
        return {"displacement": d, "finger_forces": dR[:4].reshape(2, 2), "support_forces": dlam,
                "normals": (d[(f + 1) % n] - d[(f - 1) % n]) @ ROT90.T}

    def hang(self, psi, start: ExactState | None = None, *, max_steps: int = 2000) -> ExactState:
        """The object hanging from the fingers at rest + ``psi`` (m), both supports released, by
        continuation from ``start`` (the rest state by default): the table's forces at
        ``start`` are ramped off as loads while the fingers move to ``psi``.

        ``max_steps`` bounds the continuation steps
        (:meth:`~fingerlift.fem.exact_ring.ExactRing.equilibrium`).

        Raises ExactSolveError when Newton fails.
        """
        ring, psi = self.ring, np.asarray(psi, float)
        start = self.rest_state() if start is None else start
        load0 = ring.load.copy()
        load0[self._sdofs] += start.support_forces  # in equilibrium at start
        u, R, info = ring.equilibrium(start.displacement.ravel(), self._fdofs, self.base + psi, load0=load0,
                                      max_steps=max_steps)
        disp = u.reshape(-1, 2)
        k = len(self.supports)
        return ExactState(psi.copy(), disp, ring.nodes + disp, R.reshape(2, 2), np.zeros(k), np.zeros(k, bool),
                          ring.normals(u, self.fingers), {**info, "rounds": 0})

    def path(self, psis, start: ExactState | None = None) -> list[ExactState]:
        """Equilibria along a sequence of states (m), each a warm start for the next."""
        out, state = [], start
        for psi in np.asarray(psis, float):
            state = self.solve(psi, state)
            out.append(state)
        return out


def exact_table_grasp(ring: ExactRing, fingers, start_contacts, *, max_rounds: int = 12) -> ExactGrasp:
    """The exact ring with every node but the fingers a unilateral, frictionless table contact
    (``[mechanics] table = "nodes"``), at its exact rest state, held at ``fingers``.

    The rest state is found by an active-set loop over all nodes, starting from
    ``start_contacts`` (the linear rest state's contact set): each round is an equilibrium by
    load stepping from the reference with the round's contact nodes on y = 0 and the first
    one's x held (the gauge; the table is frictionless), then the nodes that pull (reaction
    below -PULL_RTOL W) leave and the ones that sink below the table (by GAP_RTOL of the size)
    join. The grasp's "supports" are then every node but the fingers; its states carry a force
    and a flag per node (:class:`ExactState`'s ``support_forces`` and ``active``).

    Raises
    ------
    ExactSolveError
        Newton failed, the set did not settle in ``max_rounds`` rounds, or fewer than two nodes
        apart hold the rotation.
    """
    f1, f2 = (int(f) for f in fingers)
    cand = np.array([i for i in range(ring.n) if i not in (f1, f2)])
    active = np.isin(cand, np.asarray(start_contacts, int))
    W, size = ring.weight, ring.size
    for _ in range(max_rounds):
        on = cand[active]
        if len(on) < 2 or np.ptp(ring.nodes[on, 0]) <= 1e-9 * size:
            raise ExactSolveError("no exact rest state: fewer than two table contacts apart hold the rotation")
        fixed = np.concatenate([2 * on + 1, [2 * on[0]]])
        values = np.concatenate([-ring.nodes[on, 1], [0.0]])
        try:
            u, R, info = ring.equilibrium(np.zeros(2 * ring.n), fixed, values, load0=np.zeros(2 * ring.n),
                                          max_halvings=16)
        except ExactSolveError as exc:
            raise ExactSolveError(f"no exact rest state with every node on the table: {exc}") from None
        R = ring.gradient(u)[fixed] - ring.load[fixed]
        lam = np.zeros(len(cand))
        lam[active] = R[:-1]
        gap = ring.nodes[cand, 1] + u[2 * cand + 1]
        pulling = active & (lam < -PULL_RTOL * W)
        sinking = ~active & (gap < -GAP_RTOL * size)
        if not pulling.any() and not sinking.any():
            break
        active = (active & ~pulling) | sinking
    else:
        raise ExactSolveError(f"the exact rest contact set did not settle in {max_rounds} rounds")
    lam_u = ring.tangent_eigenvalues(u, fixed, 1)[0]
    lam_K = ring.tangent_eigenvalues(np.zeros_like(u), fixed, 1)[0]
    stability = float(lam_u / lam_K)
    disp = u.reshape(-1, 2)
    rest = ExactRest(ring.nodes + disp, disp, np.where(active, lam, 0.0), float(R[-1]), float(lam_u), stability,
                     bool(stability > STABLE_RTOL), ring.self_intersecting(u), float(np.linalg.norm(disp, axis=1).max()),
                     info)
    return ExactGrasp(ring, rest, (f1, f2), tuple(int(c) for c in cand), rest_active=active)

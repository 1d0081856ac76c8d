"""An engine-neutral scene of a plan: what every engine exporter and replay starts from.

A plan folder's ``plan.json`` holds the planned path and (key ``scenario_input``, written by
``fingerlift plan``) the scenario it was planned from. :func:`scene_from_plan` rebuilds the
object and turns both into a :class:`Scene` in the 3-D frame of fingerlift (x horizontal, y up
with gravity along -y, z the depth axis; the table is the plane y = 0): the 2-D object extruded
to its depth, -w/2 <= z <= w/2, the two fingertips as cylinders along z (the 2-D rounded
fingertip extruded) moved kinematically, and their trajectory, a polyline through the path's
vertices in fingertip-centre positions. The engines carry over the material (E, nu, rho), the
friction coefficient mu of the fingertips, a frictionless table and gravity.

Rings are modelled by the engines as a closed chain of rigid wall segments with bending springs
(:class:`RingChain`), solids by a tetrahedral mesh (:class:`~fingerlift.engines.mesh.TetMesh`).
A 3-D object (``kind = "solid3d"``) keeps its own tetrahedral mesh (its vertices and corner
tetrahedra: the engines' elements are linear), its fingertips are spheres of the grasp's
``finger_radius`` (or, for ``finger_shape = "cylinder"``, capsules along ``finger_axis``), and the
plan's coordinates are the six fingertip-centre displacements (finger 1 x, y, z, finger 2 x, y, z).
"""

from __future__ import annotations

import importlib
import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..constants import GRAVITY
from ..errors import InputError
from .mesh import TetMesh, extrude

#: fingertip radius (m) for ring scenarios, whose fingers the paper treats as points
HOLLOW_FINGER_RADIUS = 0.005
#: the optional extra that installs each engine's Python package
EXTRAS = {"mujoco": ("mujoco", "fingerlift[mujoco]"), "drake": ("pydrake", "fingerlift[drake]")}
#: the motions a scene can follow: the planned path, or the straight squeeze from rest to the goal
MOTIONS = ("path", "straight")


class EngineMissing(InputError):
    """The engine's Python package is not installed (names the extra to install)."""


def require(engine: str):
    """Import an engine's Python module, or raise :class:`EngineMissing` naming the extra.

    Parameters
    ----------
    engine : str
        ``"mujoco"`` or ``"drake"``.
    """
    module, extra = EXTRAS[engine]
    try:
        return importlib.import_module(module)
    except ImportError:
        raise EngineMissing(f"the {engine} engine is not installed; install it with pip install '{extra}' "
                            f"(or pip install -e '.[{engine}]' in a checkout)", key="--engine") from None


@dataclass(frozen=True)
class RingChain:
    """A ring as a closed chain of rigid wall segments joined by bending springs.

    Segment ``i`` runs from centre-line node ``i`` to node ``i + 1``; it is a box of the
    segment's length, the wall thickness h in the plane and the depth w along z. The joint at
    node ``i`` is a hinge about z with the stiffness of the ring's bending energy
    E I / 2 * sum (turning angle_i)^2 / l_i (E I = E w h^3 / 12, l_i the mean of the two
    segment lengths at node i), which is the exact ring's turning-angle bending energy; the
    segments do not stretch (E w h is 10^5 to 10^6 times the bending stiffness over l^2 here).

    Attributes
    ----------
    centre : (n, 2) ndarray
        Centre-line nodes (m), counter-clockwise, placed on the table.
    wall : float
        In-plane wall thickness h (m).
    """

    centre: np.ndarray
    wall: float

    @property
    def lengths(self) -> np.ndarray:
        """Segment lengths l_i = |p_i+1 - p_i| (m)."""
        return np.linalg.norm(np.roll(self.centre, -1, axis=0) - self.centre, axis=1)

    def hinge_stiffness(self, bending_stiffness: float) -> np.ndarray:
        """k_i = E I / ((l_i-1 + l_i) / 2) (N m / rad) of the hinge at every node."""
        ln = self.lengths
        return bending_stiffness / (0.5 * (np.roll(ln, 1) + ln))


@dataclass(frozen=True)
class Scene:
    """A plan, ready for an engine.

    Attributes
    ----------
    kind : str
        ``"hollow"``, ``"solid"`` (or ``"solid3d"``).
    name : str
        The scenario's name.
    motion : str
        ``"path"`` (the planned path) or ``"straight"`` (the straight squeeze rest -> goal).
    mu, kappa : float
        Fingertip friction coefficient and the planner's cone narrowing.
    young, poisson, density : float
        Material (Pa, -, kg/m^3).
    depth : float
        Extent along z (m).
    mass : float
        The object's mass (kg).
    size : float
        Its largest extent in the plane (m).
    finger_radius : float
        Fingertip radius (m).
    finger_shape : str
        ``"capsule"``: a cylinder with round ends along ``finger_axis`` (the 2-D rounded
        fingertip extruded); ``"sphere"``: a spherical fingertip (3-D objects).
    finger_axis : int
        Capsules: the axis (0, 1, 2 for x, y, z) they lie along.
    finger_length : float
        Capsules: the length of the cylindrical part (m), longer than the object along the axis.
    finger_start : (2, 3) ndarray
        Fingertip centres at the start (m), touching the resting object.
    waypoints : (k, 2, 3) ndarray
        Fingertip centres at the motion's vertices (m), the start first, the goal last.
    states : (k, d) ndarray
        The same vertices in the plan's own coordinates (Psi for rings, Phi for solids, the six
        fingertip-centre displacements for 3-D objects).
    mesh : TetMesh or None
        Solids: the volume mesh (m).
    ring : RingChain or None
        Rings: the segment chain.
    bending_stiffness : float or None
        Rings: E I = E w h^3 / 12 (N m^2).
    plan : dict
        The plan.json it came from.
    """

    kind: str
    name: str
    motion: str
    mu: float
    kappa: float
    young: float
    poisson: float
    density: float
    depth: float
    mass: float
    size: float
    finger_radius: float
    finger_start: np.ndarray
    waypoints: np.ndarray
    states: np.ndarray
    mesh: TetMesh | None = None
    ring: RingChain | None = None
    bending_stiffness: float | None = None
    plan: dict = field(default_factory=dict, repr=False)
    scenario: object = field(default=None, repr=False)
    finger_shape: str = "capsule"
    finger_axis: int = 2
    finger_length: float | None = None

    @property
    def dim(self) -> int:
        """2 for the 2-D scenarios (forces compared in the x-y plane), 3 for 3-D objects."""
        return 3 if self.kind == "solid3d" else 2

    @property
    def capsule_half_length(self) -> float:
        """Half the length of a capsule fingertip's cylindrical part (m)."""
        if self.finger_length is not None:
            return 0.5 * self.finger_length
        return 0.6 * self.depth + self.finger_radius

    @property
    def gravity(self) -> np.ndarray:
        """Gravity (m/s^2) along -y."""
        return np.array([0.0, -GRAVITY, 0.0])

    @property
    def weight(self) -> float:
        """m g (N)."""
        return self.mass * GRAVITY

    @property
    def path_length(self) -> float:
        """Length of the motion in the plan's coordinates (m)."""
        return float(np.linalg.norm(np.diff(self.states, axis=0), axis=1).sum())

    def fraction_of(self, states: np.ndarray) -> np.ndarray:
        """Arc-length fraction (0 at the start, 1 at the goal) of points on the motion's polyline.

        Each point is projected onto the nearest segment.
        """
        states = np.atleast_2d(np.asarray(states, float))
        seg = np.linalg.norm(np.diff(self.states, axis=0), axis=1)
        cum = np.concatenate([[0.0], np.cumsum(seg)])
        total = max(cum[-1], 1e-300)
        out = np.empty(len(states))
        for k, p in enumerate(states):
            best, where = np.inf, 0.0
            for i, (a, b) in enumerate(zip(self.states[:-1], self.states[1:])):
                d = b - a
                t = float(np.clip((p - a) @ d / max(d @ d, 1e-300), 0.0, 1.0))
                dist = np.linalg.norm(a + t * d - p)
                if dist < best - 1e-15:
                    best, where = dist, cum[i] + t * seg[i]
            out[k] = where / total
        return out

    def centres_at(self, fraction: np.ndarray) -> np.ndarray:
        """Fingertip centres (..., 2, 3) at arc-length fractions of the motion (m)."""
        fraction = np.asarray(fraction, float)
        seg = np.linalg.norm(np.diff(self.states, axis=0), axis=1)
        cum = np.concatenate([[0.0], np.cumsum(seg)]) / max(seg.sum(), 1e-300)
        flat = self.waypoints.reshape(len(self.waypoints), -1)
        out = np.stack([np.interp(fraction.ravel(), cum, flat[:, j]) for j in range(flat.shape[1])], axis=-1)
        return out.reshape(fraction.shape + (2, 3))


def read_plan(plan_dir) -> dict:
    """``plan_dir/plan.json`` as a dictionary (InputError naming the file when unusable)."""
    path = Path(plan_dir)
    file = path / "plan.json" if path.is_dir() else path
    try:
        data = json.loads(file.read_text(encoding="utf-8"))
    except OSError as exc:
        raise InputError(f"cannot read plan.json ({exc.strerror or exc})", source=str(file)) from None
    except json.JSONDecodeError as exc:
        raise InputError(f"not a JSON file ({exc.msg}, line {exc.lineno})", source=str(file)) from None
    if not isinstance(data, dict) or data.get("kind") not in ("hollow", "solid", "solid3d"):
        raise InputError("not a fingerlift plan.json (no kind 'hollow', 'solid' or 'solid3d')", key="kind", source=str(file))
    return data


def scenario_of(plan: dict, source: str, scenario_file=None):
    """The scenario a plan was made from: ``scenario_file`` if given, else plan.json's ``scenario_input``."""
    from ..scenario import Scenario, load_scenario

    if scenario_file is not None:
        return load_scenario(scenario_file)
    data = plan.get("scenario_input")
    if not isinstance(data, dict):
        raise InputError("plan.json has no scenario_input (written by fingerlift plan since the engine export); "
                         "plan again, or give the scenario with --scenario", key="scenario_input", source=source)
    return Scenario.from_dict(data, source=f"{source} (scenario_input)")


def _motion_states(plan: dict, motion: str, source: str) -> np.ndarray:
    if not plan.get("feasible") or not plan.get("path"):
        raise InputError("the plan is infeasible: there is no path to export", key="feasible", source=source)
    path = np.asarray(plan["path"], float)
    if motion == "straight":
        return np.stack([path[0], path[-1]])
    return path


#: solids: the engine mesh's largest triangle, in multiples of the scenario's (same boundary nodes)
ENGINE_COARSENING = 10.0


def scene_from_plan(plan_dir, motion: str = "path", scenario_file=None, layers: int = 1,
                    coarsening: float = ENGINE_COARSENING) -> Scene:
    """Build the :class:`Scene` of a plan folder (or a plan.json file).

    Parameters
    ----------
    plan_dir : path
        A folder written by ``fingerlift plan`` (or its plan.json).
    motion : str
        ``"path"``: the planned path; ``"straight"``: the straight squeeze from rest to its goal.
    scenario_file : path, optional
        The scenario TOML, for a plan.json written before it carried ``scenario_input``.
    layers : int
        Solids: prism layers through the depth of the extruded mesh.
    coarsening : float
        Solids: the engine's mesh has the scenario's boundary nodes and interior triangles up to
        ``coarsening`` times the scenario's largest triangle area (an explicit engine's cost
        grows with the nodes; 1 keeps the planner's mesh).

    Raises
    ------
    InputError
        Unreadable or infeasible plan, no scenario, an unknown motion.
    """
    if motion not in MOTIONS:
        raise InputError(f"must be one of {', '.join(MOTIONS)} (got {motion!r})", key="--motion")
    plan = read_plan(plan_dir)
    source = str(Path(plan_dir))
    sc = scenario_of(plan, source, scenario_file)
    if sc.kind != plan["kind"]:
        raise InputError(f"the scenario is {sc.kind!r} but the plan {plan['kind']!r}", key="kind", source=source)
    states = _motion_states(plan, motion, source)
    obj = sc.build_object()
    m, g = sc.spec.material, sc.spec.grasp
    depth = sc.spec.object.depth if sc.kind != "solid3d" else float(np.ptp(obj.nodes[:, 2]))
    common = dict(name=sc.name, motion=motion, mu=g.mu, kappa=g.kappa, young=m.young, poisson=m.poisson,
                  density=m.density, depth=depth, plan=plan, scenario=sc, states=states,
                  size=float(np.ptp(obj.nodes, axis=0).max()))
    if sc.kind == "hollow":
        return _hollow_scene(plan, obj, g, states, common)
    if sc.kind == "solid":
        from ..fem.solid import default_max_area

        o = sc.spec.object
        area = (o.max_area or default_max_area(sc.outline)) * coarsening
        engine_obj = obj if coarsening == 1 else sc.replace(object={"max_area": area}).build_object()
        return _solid_scene(plan, engine_obj, g, states, layers, common)
    return _solid3d_scene(plan, obj, g, states, common, source)


def _hollow_scene(plan, obj, grasp, states, common) -> Scene:
    """Rings: each fingertip touches the wall's outer face at its finger node, along the rest normal."""
    radius = grasp.finger_radius or HOLLOW_FINGER_RADIUS
    rest = np.asarray(plan["gravity_displacement"], float)
    up = np.array([0.0, 0.5 * obj.wall])  # the outline is the wall's centre line: its outer face on the table
    deformed = obj.nodes + rest + up
    fingers = list(plan["fingers"])
    tangent = np.roll(deformed, -1, axis=0) - np.roll(deformed, 1, axis=0)
    outward = np.column_stack([tangent[:, 1], -tangent[:, 0]])  # counter-clockwise ring: outward
    outward /= np.linalg.norm(outward, axis=1, keepdims=True)
    contact = deformed[fingers] + 0.5 * obj.wall * outward[fingers]
    start2 = contact + radius * outward[fingers]
    start = np.column_stack([start2, np.zeros(2)])
    way = np.array([start + np.column_stack([np.reshape(q, (2, 2)), np.zeros(2)]) for q in states])
    mass = obj.weight / GRAVITY
    return Scene(kind="hollow", mass=mass, finger_radius=radius, finger_start=start, waypoints=way,
                 ring=RingChain(np.asarray(obj.nodes, float) + up, obj.wall), bending_stiffness=obj.bending_stiffness,
                 **common)


def _solid_scene(plan, obj, grasp, states, layers, common) -> Scene:
    """Solids: the fingertip centres of plan.json moved by basis @ Phi; the mesh extruded."""
    centres = np.asarray(plan["finger_centres"], float)
    basis = np.column_stack([plan["basis"]["s"], plan["basis"]["l"]])
    start = np.column_stack([centres, np.zeros(2)])
    way = np.array([start + np.column_stack([(basis @ phi).reshape(2, 2), np.zeros(2)]) for phi in states])
    mesh = extrude(obj.nodes, obj.triangles, obj.depth, layers)
    mass = obj.weight / GRAVITY
    return Scene(kind="solid", mass=mass, finger_radius=float(grasp.finger_radius), finger_start=start,
                 waypoints=way, mesh=mesh, **common)


def _solid3d_scene(plan, obj, grasp, states, common, source) -> Scene:
    """3-D objects: the object's own mesh, the fingertip centres of plan.json moved by the six
    displacements of each state."""
    if states.ndim != 2 or states.shape[1] != 6:
        raise InputError(f"a 3-D plan's path rows must have six numbers (got {states.shape[-1]})", key="path",
                         source=source)
    try:
        centres = np.asarray(plan["finger_centres"], float).reshape(2, 3)
    except (KeyError, TypeError, ValueError):
        raise InputError("a 3-D plan needs finger_centres, two rows of three numbers", key="finger_centres",
                         source=source) from None
    way = np.array([centres + np.reshape(q, (2, 3)) for q in states])
    nv = int(obj.elements[:, :4].max()) + 1  # the vertices come first (P2: then the mid-edge nodes)
    mesh = TetMesh(np.asarray(obj.nodes[:nv], float), np.asarray(obj.elements[:, :4], np.int64))
    shape = "sphere" if getattr(grasp, "finger_shape", "sphere") == "sphere" else "capsule"
    axis = "xyz".index(getattr(grasp, "finger_axis", "z") or "z")
    length = 1.2 * float(np.ptp(obj.nodes[:, axis])) + 2 * float(grasp.finger_radius)
    return Scene(kind="solid3d", mass=obj.weight / GRAVITY, finger_radius=float(grasp.finger_radius),
                 finger_start=centres, waypoints=way, mesh=mesh, finger_shape=shape, finger_axis=axis,
                 finger_length=length, **common)

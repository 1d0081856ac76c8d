"""Drake: the scene as a Python-built MultibodyPlant with an FEM deformable body, and its replay
(extra ``fingerlift[drake]``).

A solid is a Drake deformable body: the extruded tetrahedral mesh (written as a VTK file, which is
how Drake reads volume meshes), linear tetrahedra with Drake's FEM and the material model of
:attr:`DrakeSettings.material` (Drake's corotated linear elasticity by default, which stays
accurate under the rotations of a lifted object), E, nu and rho carried over. The rigid parts
are SDFormat (``scene.sdf``): the table, a box whose top face is y = 0, and two fingertips, each
a capsule along z on three prismatic joints (x, y, z) driven by Drake's implicit PD actuators
towards the trajectory. Drake only solves deformable contact with its SAP solver (a convex,
regularised approximation of Coulomb friction, which lets a sticking contact creep at a speed
set by the time step); its friction between two geometries is 2 mu1 mu2 / (mu1 + mu2), so both
object and fingertips carry mu, and the table mu = 0.

A ring, which MuJoCo models as a closed chain of hinged segments (a chain that Drake would need
to close with a loop constraint and an implicit closing spring), is here the thin-walled tube
itself: an FEM body on the wall's annulus extruded to the depth (:func:`volume_mesh`). A 3-D
object's tetrahedral mesh plugs in as a solid's does, its fingertips spheres (an SDFormat capsule
lies along its frame's z; a fingertip capsule along x or y is turned onto its axis).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import InputError
from .mesh import tube
from .scene import Scene, require
from .timeline import Record, Timing, fingertip_schedule, total_time, write_trajectory


@dataclass(frozen=True)
class DrakeSettings:
    """The engine settings of a Drake export and replay.

    Attributes
    ----------
    time_step : float
        The discrete plant's step (s).
    material : str
        ``"corotated"``, ``"linear"`` (small-strain) or ``"neohookean"``.
    stiffness_damping : float
        Rayleigh stiffness-proportional damping of the FEM body (s).
    contact_stiffness : float
        Point-contact stiffness of the rigid geometry (N/m); the deformable body's own is its FEM.
    finger_gain : float
        Stiffness of each fingertip's PD drive (N/m); its damping is critical for FINGER_MASS.
    ring_across, ring_layers : int
        Rings: rows of elements through the wall's thickness and through the depth of the tube.
    record_every : int or None
        Steps between recorded rows (None: every millisecond).
    """

    time_step: float = 1e-3
    material: str = "corotated"
    stiffness_damping: float = 0.002
    contact_stiffness: float = 1e5
    finger_gain: float = 1e5
    ring_across: int = 2
    ring_layers: int = 1
    record_every: int | None = None


#: mass of each fingertip (kg)
FINGER_MASS = 0.05


def default_settings() -> DrakeSettings:
    return DrakeSettings()


def write_vtk(mesh, path: Path) -> Path:
    """A tetrahedral mesh as a legacy VTK unstructured grid (cell type 10), as Drake reads it."""
    lines = ["# vtk DataFile Version 3.0", "fingerlift object", "ASCII", "DATASET UNSTRUCTURED_GRID",
             f"POINTS {len(mesh.nodes)} double"]
    lines += [f"{x:.12g} {y:.12g} {z:.12g}" for x, y, z in mesh.nodes]
    tets = mesh.tets
    lines.append(f"CELLS {len(tets)} {5 * len(tets)}")
    lines += [f"4 {a} {b} {c} {d}" for a, b, c, d in tets]
    lines.append(f"CELL_TYPES {len(tets)}")
    lines += ["10"] * len(tets)
    Path(path).write_text("\n".join(lines) + "\n", encoding="ascii")
    return Path(path)


def sdf(scene: Scene, settings: DrakeSettings) -> str:
    """SDFormat of the rigid parts: the table and the two driven fingertips (at their start)."""
    half = scene.capsule_half_length
    r = scene.finger_radius
    if scene.finger_shape == "sphere":
        shape = f"<sphere><radius>{r:.9g}</radius></sphere>"
        pose = ""
    else:  # SDFormat's capsule lies along its frame's z: turn it onto the fingertip's axis
        shape = f"<capsule><radius>{r:.9g}</radius><length>{2 * half:.9g}</length></capsule>"
        rpy = {0: "0 1.5707963267948966 0", 1: "1.5707963267948966 0 0", 2: "0 0 0"}[scene.finger_axis]
        pose = f"<pose>0 0 0 {rpy}</pose>"
    inertia = FINGER_MASS * r * r
    links, joints = [], []
    table = f"""  <link name="table">
    <pose>0 -0.05 0 0 0 0</pose>
    <collision name="table"><geometry><box><size>2 0.1 2</size></box></geometry>
      <drake:proximity_properties><drake:rigid_hydroelastic/><drake:mu_dynamic>0</drake:mu_dynamic><drake:mu_static>0</drake:mu_static>
        <drake:point_contact_stiffness>{settings.contact_stiffness:.9g}</drake:point_contact_stiffness>
      </drake:proximity_properties></collision>
    <visual name="table"><geometry><box><size>2 0.1 2</size></box></geometry></visual>
  </link>
  <joint name="table_weld" type="fixed"><parent>world</parent><child>table</child></joint>"""
    for k in range(2):
        x, y, z = scene.finger_start[k]
        names = [f"finger{k + 1}_carriage_x", f"finger{k + 1}_carriage_y", f"finger{k + 1}"]
        for j, name in enumerate(names):
            geom = ""
            if j == 2:
                geom = f"""
    <collision name="finger{k + 1}">{pose}<geometry>{shape}</geometry>
      <drake:proximity_properties><drake:rigid_hydroelastic/><drake:mesh_resolution_hint>{0.1 * r:.9g}</drake:mesh_resolution_hint>
        <drake:mu_dynamic>{scene.mu:.9g}</drake:mu_dynamic><drake:mu_static>{scene.mu:.9g}</drake:mu_static>
        <drake:point_contact_stiffness>{settings.contact_stiffness:.9g}</drake:point_contact_stiffness>
      </drake:proximity_properties></collision>
    <visual name="finger{k + 1}">{pose}<geometry>{shape}</geometry></visual>"""
            links.append(f"""  <link name="{name}">
    <pose>{x:.9g} {y:.9g} {z:.9g} 0 0 0</pose>
    <inertial><mass>{FINGER_MASS:.9g}</mass><inertia><ixx>{inertia:.9g}</ixx><iyy>{inertia:.9g}</iyy><izz>{inertia:.9g}</izz>
      <ixy>0</ixy><ixz>0</ixz><iyz>0</iyz></inertia></inertial>{geom}
  </link>""")
        parents = ["world", names[0], names[1]]
        for name, parent, axis, a in zip(names, parents, ("1 0 0", "0 1 0", "0 0 1"), "xyz"):
            joints.append(f"""  <joint name="finger{k + 1}_{a}" type="prismatic"><parent>{parent}</parent><child>{name}</child>
    <axis><xyz>{axis}</xyz><limit><effort>0</effort></limit></axis></joint>""")
    return ("<?xml version=\"1.0\"?>\n<sdf version=\"1.9\" xmlns:drake=\"http://drake.mit.edu\">\n"
            f"<model name=\"fingerlift_{scene.name}\">\n" + table + "\n" + "\n".join(links) + "\n" + "\n".join(joints)
            + "\n</model>\n</sdf>\n")


LOADER = '''"""Load this export in Drake: python load.py (pydrake only; no fingerlift needed)."""
import json
from pathlib import Path

from pydrake.all import (AddContactMaterial, AddMultibodyPlant, CoulombFriction, DeformableBodyConfig, DiagramBuilder,
                         GeometryInstance, Mesh, MultibodyPlantConfig, Parser, ProximityProperties, RigidTransform)
from pydrake.multibody.fem import MaterialModel

here = Path(__file__).parent
s = json.loads((here / "scene.json").read_text())
builder = DiagramBuilder()
plant, scene_graph = AddMultibodyPlant(MultibodyPlantConfig(time_step=s["settings"]["time_step"],
                                                            discrete_contact_approximation="sap"), builder)
plant.mutable_gravity_field().set_gravity_vector(s["gravity"])
Parser(plant).AddModels(str(here / "scene.sdf"))
config = DeformableBodyConfig()
config.set_youngs_modulus(s["young"]); config.set_poissons_ratio(s["poisson"]); config.set_mass_density(s["density"])
config.set_material_model({"corotated": MaterialModel.kCorotated, "linear": MaterialModel.kLinear,
                           "neohookean": MaterialModel.kNeoHookean}[s["settings"]["material"]])
config.set_stiffness_damping_coefficient(s["settings"]["stiffness_damping"])
geometry = GeometryInstance(RigidTransform(), Mesh(str(here / "object.vtk")), "object")
props = ProximityProperties()
AddContactMaterial(friction=CoulombFriction(s["mu"], s["mu"]), properties=props)
geometry.set_proximity_properties(props)
body = plant.mutable_deformable_model().RegisterDeformableBody(geometry, config, 1.0)
plant.Finalize()
diagram = builder.Build()
print(plant.num_bodies(), "rigid bodies,", plant.deformable_model().num_bodies(), "deformable body")
# trajectory.csv: the fingertip centres against time; drive the prismatic joints finger{1,2}_{x,y,z}
# to (centre - start) with PD actuators, as fingerlift.engines.drake.replay does.
'''


def _material(name: str):
    from pydrake.multibody.fem import MaterialModel

    table = {"corotated": MaterialModel.kCorotated, "linear": MaterialModel.kLinear,
             "neohookean": MaterialModel.kNeoHookean}
    if name not in table:
        raise InputError(f"must be one of {', '.join(table)} (got {name!r})", key="material")
    return table[name]


def volume_mesh(scene: Scene, settings: DrakeSettings):
    """The FEM body's tetrahedral mesh: a solid's, or a ring's thin-walled tube
    (:func:`~fingerlift.engines.mesh.tube`, ``settings.ring_across`` rows through the wall)."""
    if scene.mesh is not None:
        return scene.mesh
    return tube(scene.ring.centre, scene.ring.wall, scene.depth, settings.ring_across, settings.ring_layers)


def export(scene: Scene, out: Path, settings: DrakeSettings = DrakeSettings(), timing: Timing = Timing()) -> list[Path]:
    """Write ``scene.sdf`` (table, fingertips), ``object.vtk`` (the FEM body), ``load.py`` and
    ``trajectory.csv`` into ``out``."""
    out = Path(out)
    (out / "scene.sdf").write_text(sdf(scene, settings), encoding="utf-8")
    files = [out / "scene.sdf", write_vtk(volume_mesh(scene, settings), out / "object.vtk")]
    (out / "load.py").write_text(LOADER, encoding="utf-8")
    files.append(out / "load.py")
    files.append(write_trajectory(scene, timing, out / "trajectory.csv", 1e-3))
    return files


def build(scene: Scene, settings: DrakeSettings, folder: Path):
    """The plant (SAP, the deformable body, the driven fingertips) from files written into ``folder``.

    Returns (diagram, plant, deformable body id, actuated joints in (finger, axis) order).
    """
    require("drake")
    from pydrake.all import (AddContactMaterial, AddMultibodyPlant, CoulombFriction, DeformableBodyConfig,
                             DiagramBuilder, GeometryInstance, Mesh, MultibodyPlantConfig, Parser,
                             PdControllerGains, ProximityProperties, RigidTransform)

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "scene.sdf").write_text(sdf(scene, settings), encoding="utf-8")
    write_vtk(volume_mesh(scene, settings), folder / "object.vtk")
    builder = DiagramBuilder()
    plant, _ = AddMultibodyPlant(MultibodyPlantConfig(time_step=settings.time_step,
                                                      discrete_contact_approximation="sap"), builder)
    plant.mutable_gravity_field().set_gravity_vector(scene.gravity)
    (instance,) = Parser(plant).AddModels(str(folder / "scene.sdf"))
    config = DeformableBodyConfig()
    config.set_youngs_modulus(scene.young)
    config.set_poissons_ratio(scene.poisson)
    config.set_mass_density(scene.density)
    config.set_material_model(_material(settings.material))
    config.set_stiffness_damping_coefficient(settings.stiffness_damping)
    geometry = GeometryInstance(RigidTransform(), Mesh(str(folder / "object.vtk")), "object")
    props = ProximityProperties()
    AddContactMaterial(friction=CoulombFriction(scene.mu, scene.mu), properties=props)
    geometry.set_proximity_properties(props)
    body = plant.mutable_deformable_model().RegisterDeformableBody(geometry, config, 1.0)
    joints = []
    kd = 2.0 * math.sqrt(settings.finger_gain * FINGER_MASS * 3)
    for k in range(2):
        for a in "xyz":
            joint = plant.GetJointByName(f"finger{k + 1}_{a}", instance)
            act = plant.AddJointActuator(f"drive{k + 1}_{a}", joint)
            act.set_controller_gains(PdControllerGains(p=settings.finger_gain, d=kd))
            joints.append(joint)
    plant.Finalize()
    return builder.Build(), plant, body, joints, instance


def _radial(scene: Scene, points: np.ndarray, centre: np.ndarray) -> np.ndarray:
    """Vectors (n, 3) from the fingertip's core (its centre; a capsule's axis) to ``points`` (m)."""
    d = points - centre
    if scene.finger_shape == "sphere":
        return d
    d = d.copy()
    d[:, scene.finger_axis] = 0.0  # the capsule is longer than the object: its axis is a line
    return d


def replay(scene: Scene, settings: DrakeSettings = DrakeSettings(), timing: Timing = Timing(), progress=None,
           folder: Path | None = None) -> Record:
    """Drive the fingertips along the scene's motion in Drake and record the contact forces."""
    import tempfile

    require("drake")
    from pydrake.all import Simulator

    with tempfile.TemporaryDirectory(prefix="fingerlift-drake-") as tmp:
        diagram, plant, body, joints, instance = build(scene, settings, Path(folder or tmp))
        sim = Simulator(diagram)
        ctx = sim.get_mutable_context()
        pctx = plant.GetMyMutableContextFromRoot(ctx)
        desired = plant.get_desired_state_input_port(instance)
        actuation = plant.get_actuation_input_port(instance)
        actuation.FixValue(pctx, np.zeros(plant.num_actuated_dofs(instance)))
        dm = plant.deformable_model()
        geometry_id = dm.GetGeometryId(body)
        dt = settings.time_step
        every = settings.record_every or max(int(round(1e-3 / dt)), 1)
        steps = int(math.ceil(total_time(scene, timing) / dt))
        times = np.arange(steps + 1) * dt
        centres, phase, fraction = fingertip_schedule(scene, timing, times)
        ids = [plant.GetCollisionGeometriesForBody(plant.GetBodyByName(f"finger{k + 1}", instance))[0] for k in range(2)]
        table_id = plant.GetCollisionGeometriesForBody(plant.GetBodyByName("table", instance))[0]
        rec = Record()
        prev = None
        report = max(steps // 20, 1)
        # desired state: positions of the actuated joints in actuator order, then their velocities
        for s in range(every, steps + 1, every):
            q = (centres[s] - scene.finger_start).ravel()
            v = (centres[s] - centres[s - every]).ravel() / (every * dt)
            desired.FixValue(pctx, np.concatenate([q, v]))
            sim.AdvanceTo(times[s])
            results = plant.get_contact_results_output_port().Eval(pctx)
            force = np.zeros((2, 3))
            table = np.zeros(3)
            for i in range(results.num_deformable_contacts()):
                info = results.deformable_contact_info(i)
                a, b = info.id_A(), info.id_B()
                f = np.asarray(info.F_Ac_W().translational())
                on_obj = f if a == geometry_id else -f
                other = b if a == geometry_id else a
                if other == table_id:
                    table += on_obj
                for k in range(2):
                    if other == ids[k]:
                        force[k] += on_obj
            pos = np.asarray(dm.GetPositions(pctx, body)).T  # (3, n) -> (n, 3)
            vel = np.zeros_like(pos) if prev is None else (pos - prev) / (every * dt)
            prev = pos
            slip, normal, tangential = np.zeros(2), np.zeros(2), np.zeros(2)
            for k in range(2):
                d = _radial(scene, pos, centres[s, k])
                r = np.linalg.norm(d, axis=1)
                near = r < scene.finger_radius * 1.05 + 2e-4
                radial = d[near].mean(axis=0) if near.any() else d.mean(axis=0)  # fingertip -> object
                nrm = radial / max(np.linalg.norm(radial), 1e-300)
                fn = float(force[k] @ nrm)  # the fingertip pushes the object away from its centre
                normal[k] = max(fn, 0.0)
                tangential[k] = float(np.linalg.norm(force[k] - fn * nrm))
                if near.any():
                    vf = (centres[s, k] - centres[s - every, k]) / (every * dt)
                    rel = vel[near] - vf
                    rel_t = rel - np.outer(rel @ nrm, nrm)  # the relative velocity's tangential part
                    slip[k] = float(np.linalg.norm(rel_t.mean(axis=0)))
            rec.time.append(times[s]); rec.phase.append(int(phase[s])); rec.fraction.append(fraction[s])
            rec.centres.append(centres[s]); rec.finger_force.append(force); rec.finger_normal.append(normal)
            rec.finger_tangential.append(tangential); rec.slip_speed.append(slip); rec.table_force.append(table)
            rec.height.append(float(pos[:, 1].mean())); rec.lowest.append(float(pos[:, 1].min()))
            if progress and (s // every) % max(report // every, 1) == 0:
                progress(f"drake: t = {times[s]:.2f} of {times[-1]:.2f} s")
    return rec

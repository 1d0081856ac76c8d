"""MuJoCo: the scene as MJCF, and its replay (extra ``fingerlift[mujoco]``).

The model keeps fingerlift's frame (gravity along -y, the table the plane y = 0 with its normal
+y, z the depth axis). The table is frictionless (the paper's); each fingertip is a capsule along z, longer than the object's depth (a sphere for 3-D objects), with friction mu, on
three slide joints whose positions are prescribed: a joint equality per slide, its target
(``polycoef[0]``, the displacement from the start) set at every step from the trajectory. (A mocap
body would not do: its motion does not enter the contact velocities, so friction would hold the
object still while the fingertip slid past it.) The object's friction is mu too; the table's contacts take the table's friction 0 (its
``priority`` is higher, so its parameters win).

* A solid is a ``flexcomp`` of type ``direct``, its points and tetrahedra those of the extruded (or 3-D)
  mesh, with ``elasticity`` (E, nu; MuJoCo's linear-elastic tetrahedra) and the object's mass
  spread over the vertices; it is integrated by MuJoCo's ``discrete`` integrator, which treats
  the flex elasticity implicitly (stable at millisecond steps).
* A ring is a closed chain of box segments (:class:`~fingerlift.engines.scene.RingChain`): the
  first segment free in the plane (slides along x and y, hinge about z), every other hinged to
  its predecessor at its node with the bending stiffness as joint stiffness, the chain closed by
  a ``connect`` equality at node 0, whose bending spring is a fixed tendon over all hinges
  (the turning angle at node 0 is minus the sum of the others').

Contact: ``cone`` (elliptic by default: the Coulomb cone itself; pyramidal is its polyhedral
approximation), ``impratio`` (the ratio of frictional to normal constraint impedance; large
values make friction harder, i.e. less creep while sticking) and ``noslip_iterations`` (a
post-processing pass that removes creep) are the settings that matter for slip; the contact
time constant ``solref`` sets the contact stiffness (penetration under load).
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from .scene import Scene, require
from .timeline import Record, Timing, fingertip_schedule, total_time, write_trajectory


class EngineDiverged(RuntimeError):
    """The simulation became unstable (MuJoCo reset it); its results would be meaningless."""


#: mass of each fingertip (kg); gravity-compensated, its motion prescribed by joint equalities
FINGER_MASS = 0.05


@dataclass(frozen=True)
class MujocoSettings:
    """The engine settings of an export and a replay.

    Attributes
    ----------
    timestep : float or None
        Time step (s); None: 1 ms for solids, 0.25 ms for rings (whose light segments
        chatter on the table at 1 ms).
    cone : str
        ``"elliptic"`` or ``"pyramidal"``.
    impratio : float
        Frictional-to-normal impedance ratio (>= 1).
    noslip_iterations : int
        Iterations of MuJoCo's no-slip pass (0: off).
    solref : float or None
        Contact time constant (s); None: 2 time steps.
    solimp : tuple
        Contact impedance (d0, dwidth, width): near 1, the contact is stiff (the force per
        penetration grows as d / (1 - d)).
    damping : float
        Solids: the flex elasticity's damping (s, a Rayleigh stiffness factor); rings: the hinge
        damping as a multiple of the hinge stiffness (s).
    armature : float
        Rings: added rotational inertia of every hinge (kg m^2); it slows the chain's bending
        waves so that a larger step is stable, and does not change a quasi-static equilibrium.
    record_every : int or None
        Steps between recorded rows; None: every millisecond.
    """

    timestep: float | None = None
    cone: str = "elliptic"
    impratio: float = 10.0
    noslip_iterations: int = 0
    solref: float | None = None
    solimp: tuple = (0.99, 0.999, 0.001)
    damping: float = 0.002
    armature: float = 1e-7
    record_every: int | None = None

    def step(self, scene: Scene) -> float:
        if self.timestep is not None:
            return self.timestep
        return 1e-3 if scene.kind != "hollow" else 2.5e-4

    def contact_time(self, scene: Scene) -> float:
        return self.solref if self.solref is not None else 2.0 * self.step(scene)


def _f(values) -> str:
    return " ".join(f"{float(v):.9g}" for v in np.ravel(values))


def mjcf(scene: Scene, settings: MujocoSettings = MujocoSettings()) -> str:
    """The scene as an MJCF document (a string), fingertips at their start."""
    dt = settings.step(scene)
    root = ET.Element("mujoco", model=f"fingerlift-{scene.name}")
    ET.SubElement(root, "compiler", angle="radian", autolimits="true")
    integrator = "discrete" if scene.mesh is not None else "implicitfast"
    ET.SubElement(root, "option", timestep=f"{dt:.9g}", gravity=_f(scene.gravity), integrator=integrator,
                  cone=settings.cone, impratio=f"{settings.impratio:.9g}",
                  noslip_iterations=str(int(settings.noslip_iterations)), iterations="100", tolerance="1e-10")
    ET.SubElement(root, "size", memory="200M")
    option = root.find("option")
    ET.SubElement(option, "flag", refsafe="disable")  # allow contact time constants below 2 steps
    solref = _f([settings.contact_time(scene), 1.0])
    solimp = _f(settings.solimp)
    world = ET.SubElement(root, "worldbody")
    ET.SubElement(world, "light", pos="0 1 1", dir="0 -1 -1")
    ET.SubElement(world, "geom", name="table", type="plane", size="1 1 0.01", zaxis="0 1 0",
                  friction="0 0 0", priority="1", rgba="0.8 0.8 0.8 1", solref=solref, solimp=solimp)
    half = scene.capsule_half_length
    eq = ET.SubElement(root, "equality")
    for k in range(2):
        b = ET.SubElement(world, "body", name=f"finger{k + 1}", pos=_f(scene.finger_start[k]), gravcomp="1")
        for axis, name in zip(("1 0 0", "0 1 0", "0 0 1"), "xyz"):
            ET.SubElement(b, "joint", name=f"finger{k + 1}_{name}", type="slide", axis=axis)
        shape = {"size": _f([scene.finger_radius])} if scene.finger_shape == "sphere" else {
            "size": _f([scene.finger_radius, half]), "zaxis": _f(np.eye(3)[scene.finger_axis])}
        ET.SubElement(b, "geom", name=f"finger{k + 1}", type=scene.finger_shape, **shape,
                      mass=f"{FINGER_MASS:.9g}", friction=_f([scene.mu, 0, 0]), condim="3", solref=solref,
                      solimp=solimp, rgba="0.9 0.3 0.2 1")
        for name in "xyz":  # the fingertip's displacement from its start: polycoef[0], set every step
            ET.SubElement(eq, "joint", name=f"drive{k + 1}_{name}", joint1=f"finger{k + 1}_{name}",
                          polycoef="0 0 0 0 0", solref=_f([2.0 * dt, 1.0]), solimp="0.9999 0.9999 0.001")
    if scene.mesh is not None:
        _flex(world, scene, settings, solref, solimp)
    else:
        _chain(root, world, scene, settings, solref, solimp)
    ET.indent(root)
    return ET.tostring(root, encoding="unicode") + "\n"


def _flex(world, scene: Scene, settings: MujocoSettings, solref: str, solimp: str) -> None:
    mesh = scene.mesh
    fc = ET.SubElement(world, "flexcomp", name="object", type="direct", dim="3", point=_f(mesh.nodes),
                       element=" ".join(str(int(i)) for i in mesh.tets.ravel()), mass=f"{scene.mass:.9g}",
                       radius="0", rgba="0.3 0.5 0.9 1")
    ET.SubElement(fc, "elasticity", young=f"{scene.young:.9g}", poisson=f"{scene.poisson:.9g}",
                  damping=f"{settings.damping:.9g}")
    ET.SubElement(fc, "contact", condim="3", friction=_f([scene.mu, 0, 0]), selfcollide="none", solref=solref, solimp=solimp)
    ET.SubElement(fc, "edge", equality="false")


def _chain(root, world, scene: Scene, settings: MujocoSettings, solref: str, solimp: str) -> None:
    ring = scene.ring
    p = ring.centre
    n = len(p)
    ln = ring.lengths
    k = ring.hinge_stiffness(scene.bending_stiffness)
    area = ring.wall * scene.depth
    parent = world
    for i in range(n):
        pos = p[i] - (p[i - 1] if i else np.zeros(2))
        body = ET.SubElement(parent, "body", name=f"seg{i}", pos=_f([pos[0], pos[1], 0.0]))
        if i == 0:
            for axis, name in (("1 0 0", "x"), ("0 1 0", "y")):
                ET.SubElement(body, "joint", name=f"root_{name}", type="slide", axis=axis)
            ET.SubElement(body, "joint", name="root_z", type="hinge", axis="0 0 1")
        else:
            ET.SubElement(body, "joint", name=f"hinge{i}", type="hinge", axis="0 0 1", stiffness=f"{k[i]:.9g}",
                          damping=f"{settings.damping * k[i]:.9g}", armature=f"{settings.armature:.9g}")
        d = p[(i + 1) % n] - p[i]
        ET.SubElement(body, "geom", name=f"seg{i}", type="box", size=_f([0.5 * ln[i], 0.5 * ring.wall, 0.5 * scene.depth]),
                      pos=_f([0.5 * d[0], 0.5 * d[1], 0.0]), euler=_f([0.0, 0.0, math.atan2(d[1], d[0])]),
                      mass=f"{scene.density * area * ln[i]:.9g}", friction=_f([scene.mu, 0, 0]), condim="3", solref=solref, solimp=solimp,
                      contype="1", conaffinity="1", rgba="0.3 0.5 0.9 1")
        parent = body
    eq = root.find("equality")
    last = p[0] - p[n - 1]
    ET.SubElement(eq, "connect", body1=f"seg{n - 1}", body2="seg0", anchor=_f([last[0], last[1], 0.0]),
                  solref=_f([2.0 * settings.step(scene), 1.0]))
    tendon = ET.SubElement(root, "tendon")
    fixed = ET.SubElement(tendon, "fixed", name="closure_bending", stiffness=f"{k[0]:.9g}", springlength="0",
                          damping=f"{settings.damping * k[0]:.9g}")
    for i in range(1, n):
        ET.SubElement(fixed, "joint", joint=f"hinge{i}", coef="1")
    contact = ET.SubElement(root, "contact")
    for i in range(n):  # neighbouring segments share a node: they must not collide with each other
        ET.SubElement(contact, "exclude", body1=f"seg{i}", body2=f"seg{(i + 1) % n}")


def export(scene: Scene, out: Path, settings: MujocoSettings = MujocoSettings(), timing: Timing = Timing()) -> list[Path]:
    """Write ``model.xml`` and ``trajectory.csv`` (time, both fingertip centres) into ``out``."""
    out = Path(out)
    model = out / "model.xml"
    model.write_text(mjcf(scene, settings), encoding="utf-8")
    return [model, write_trajectory(scene, timing, out / "trajectory.csv", 1e-3)]


class _Probe:
    """Reads contact forces and slip speeds from MuJoCo's data, per fingertip and the table."""

    def __init__(self, mj, model, scene: Scene):
        self.mj, self.m = mj, model
        self.fingers = [mj.mj_name2id(model, mj.mjtObj.mjOBJ_GEOM, f"finger{k + 1}") for k in range(2)]
        self.table = mj.mj_name2id(model, mj.mjtObj.mjOBJ_GEOM, "table")
        self.flex = scene.mesh is not None
        self.root = None if self.flex else mj.mj_name2id(model, mj.mjtObj.mjOBJ_BODY, "seg0")
        self.f6 = np.zeros(6)
        self.pyramid = model.opt.cone == mj.mjtCone.mjCONE_PYRAMIDAL

    def tangential_velocity(self, d, c) -> np.ndarray:
        """Velocity of side 2 relative to side 1 along the contact's two tangents (m/s)."""
        a = c.efc_address
        if a < 0:
            return np.zeros(2)
        if self.pyramid:  # rows n +- mu_j t_j: their difference is 2 mu_j t_j . v
            v = d.efc_vel[a:a + 4]
            mu = max(c.friction[0], 1e-12)
            return np.array([(v[0] - v[1]) / (2 * mu), (v[2] - v[3]) / (2 * mu)])
        return np.array(d.efc_vel[a + 1:a + 3])

    def read(self, d) -> dict:
        """Per fingertip its total force on the object, summed normal force and force-weighted
        relative tangential speed; the table's total force on the object."""
        mj = self.mj
        force = np.zeros((2, 3))
        normal = np.zeros(2)
        slip_w = np.zeros(2)
        table = np.zeros(3)
        for i in range(d.ncon):
            c = d.contact[i]
            g1, g2 = int(c.geom[0]), int(c.geom[1])
            mj.mj_contactForce(self.m, d, i, self.f6)
            frame = np.asarray(c.frame).reshape(3, 3)
            world = self.f6[:3] @ frame  # force on side 2 from side 1, world frame
            if g1 == self.table or g2 == self.table:
                table += world if g1 == self.table else -world
                continue
            for k, g in enumerate(self.fingers):
                if g in (g1, g2):
                    on_obj = world if g == g1 else -world  # side 1 is the fingertip: side 2 the object
                    force[k] += on_obj
                    normal[k] += self.f6[0]
                    vt = self.tangential_velocity(d, c)
                    slip_w[k] += self.f6[0] * float(np.linalg.norm(vt))  # relative tangential speed
        return {"force": force, "normal": normal, "slip": np.divide(slip_w, normal, out=np.zeros(2), where=normal > 0),
                "table": table}

    def height(self, d) -> tuple[float, float]:
        if self.flex:
            y = d.flexvert_xpos[:, 1]
            return float(y.mean()), float(y.min())
        com = float(d.subtree_com[self.root][1])
        lowest = min(float(d.geom_xpos[g][1]) for g in range(self.m.ngeom) if self.m.geom_bodyid[g] > 2)
        return com, lowest


def load(model_xml: str):
    """Compile an MJCF string with MuJoCo: (mujoco module, MjModel)."""
    mj = require("mujoco")
    return mj, mj.MjModel.from_xml_string(model_xml)


def replay(scene: Scene, settings: MujocoSettings = MujocoSettings(), timing: Timing = Timing(),
           progress=None) -> Record:
    """Drive the fingertips along the scene's motion in MuJoCo and record the contact forces.

    Returns
    -------
    Record
        One row every ``settings.record_every`` steps; forces on the object (N).
    """
    mj, model = load(mjcf(scene, settings))
    data = mj.MjData(model)
    probe = _Probe(mj, model, scene)
    drives = [mj.mj_name2id(model, mj.mjtObj.mjOBJ_EQUALITY, f"drive{k + 1}_{a}") for k in range(2) for a in "xyz"]
    dt = model.opt.timestep
    steps = int(math.ceil(total_time(scene, timing) / dt))
    times = (np.arange(steps + 1)) * dt
    centres, phase, fraction = fingertip_schedule(scene, timing, times)
    rec = Record()
    every = settings.record_every or max(int(round(1e-3 / dt)), 1)
    report = max(steps // 20, 1)
    for s in range(1, steps + 1):
        model.eq_data[drives, 0] = (centres[s] - scene.finger_start).ravel()
        mj.mj_step(model, data)
        if not np.isfinite(data.qacc).all() or data.warning[mj.mjtWarning.mjWARN_BADQACC].number:
            raise EngineDiverged(f"MuJoCo diverged at t = {times[s]:.4g} s (lower the time step)")
        if s % every == 0 or s == steps:
            r = probe.read(data)
            f = r["force"]
            com, low = probe.height(data)
            rec.time.append(times[s]); rec.phase.append(int(phase[s])); rec.fraction.append(fraction[s])
            rec.centres.append(centres[s]); rec.finger_force.append(f); rec.finger_normal.append(r["normal"])
            rec.finger_tangential.append(np.sqrt(np.maximum(np.linalg.norm(f, axis=1) ** 2 - r["normal"] ** 2, 0.0)))
            rec.slip_speed.append(r["slip"]); rec.table_force.append(r["table"])
            rec.height.append(com); rec.lowest.append(low)
        if progress and s % report == 0:
            progress(f"mujoco: t = {times[s]:.2f} of {times[-1]:.2f} s")
    return rec


def default_settings() -> MujocoSettings:
    """The settings an export and a replay use unless told otherwise."""
    return MujocoSettings()


def with_settings(settings: MujocoSettings, **changes) -> MujocoSettings:
    """A copy of ``settings`` with some values changed."""
    return replace(settings, **changes)

"""3-D objects in the engines: a hand-made solid3d plan.json of the sponge block exported and replayed.

The plan (``sponge_plan``) squeezes spherical fingertips into the block's two end faces and lifts;
the engine's scene is the scenario's own tetrahedral mesh. Without MuJoCo or Drake their tests
are skipped.
"""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest
from sponge_plan import sponge_plan

import fingerlift as fl
from fingerlift.cli import main
from fingerlift.constants import GRAVITY
from fingerlift.engines.run import export_plan
from fingerlift.engines.scene import scene_from_plan
from fingerlift.engines.timeline import Timing, total_time
from fingerlift.errors import InputError

TIMING = Timing(speed=0.01, settle=0.1, extra_lift=0.002, hold=0.3)


@pytest.fixture(scope="module")
def plan3d(tmp_path_factory):
    return sponge_plan(tmp_path_factory.mktemp("sponge") / "plan")


def test_solid3d_scene(plan3d):
    """The scene is the scenario's own mesh, spherical fingertips at finger_centres moved by psi."""
    scene = scene_from_plan(plan3d)
    plan = json.loads((plan3d / "plan.json").read_text())
    obj = fl.Scenario.from_dict(plan["scenario_input"]).build_object()
    assert scene.kind == "solid3d" and scene.dim == 3 and scene.finger_shape == "sphere"
    assert scene.finger_radius == plan["finger_radius"]
    assert np.array_equal(scene.mesh.nodes, obj.nodes[:obj.n_vertices])
    assert np.array_equal(scene.mesh.elements, obj.elements[:, :4])
    assert (scene.mesh.volumes() > 0).all()
    assert scene.mesh.volumes().sum() * scene.density == pytest.approx(scene.mass, rel=1e-12)
    assert scene.mass * GRAVITY == pytest.approx(obj.weight, rel=1e-12)
    for q, way in zip(plan["path"], scene.waypoints):
        assert np.allclose(way, np.asarray(plan["finger_centres"]) + np.reshape(q, (2, 3)))
    # each fingertip touches the resting block's end face: its centre one radius outside the face
    assert np.allclose(np.abs(scene.finger_start[:, 0]), 0.04 + scene.finger_radius)
    assert scene.path_length == pytest.approx(np.sqrt(2) * (5e-4 + 3e-3))


def test_solid3d_path_rows_need_six_numbers(plan3d, tmp_path):
    data = json.loads((plan3d / "plan.json").read_text())
    data["path"] = [row[:4] for row in data["path"]]
    (tmp_path / "plan.json").write_text(json.dumps(data))
    with pytest.raises(InputError, match="six numbers"):
        scene_from_plan(tmp_path)


def test_solid3d_export_loads_in_mujoco(plan3d, tmp_path):
    mujoco = pytest.importorskip("mujoco")
    files = export_plan(plan3d, "mujoco", tmp_path / "export", timing=TIMING)
    assert {"model.xml", "trajectory.csv", "scene.json"} <= {f.name for f in files}
    scene = scene_from_plan(plan3d)
    model = mujoco.MjModel.from_xml_path(str(tmp_path / "export" / "model.xml"))
    assert model.nflex == 1 and model.nflexvert == len(scene.mesh.nodes) and model.nflexelem == len(scene.mesh.elements)
    assert model.nbody == 1 + 2 + len(scene.mesh.nodes)
    tips = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, f"finger{k}") for k in (1, 2)]
    assert all(model.geom_type[g] == mujoco.mjtGeom.mjGEOM_SPHERE for g in tips)
    assert np.allclose(model.geom_size[tips, 0], scene.finger_radius)
    bodies = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, f"finger{k}") for k in (1, 2)]
    assert model.body_mass.sum() - model.body_mass[bodies].sum() == pytest.approx(scene.mass, rel=1e-6)
    with open(tmp_path / "export" / "trajectory.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == round(total_time(scene, TIMING) / 1e-3) + 1
    end = np.array([[float(rows[-1][f"finger{k}_{a}"]) for a in "xyz"] for k in (1, 2)])
    assert np.allclose(end, scene.waypoints[-1] + [0.0, TIMING.extra_lift, 0.0], atol=1e-9)


def test_solid3d_lifted_and_held_in_mujoco(plan3d, tmp_path, capsys):
    """``fingerlift engine-replay`` of the 3-D plan: the block hangs from the two fingertips, whose
    vertical forces carry its weight (equilibrium, within 3 % for the soft contacts and the
    lifting's inertia), and Coulomb's friction W / (2 N) that hanging needs at each side is below mu."""
    pytest.importorskip("mujoco")
    out = tmp_path / "replay"
    rc = main(["engine-replay", str(plan3d), "--engine", "mujoco", "--speed", "0.01", "--hold", "0.3",
               "--extra-lift", "0.002", "--out", str(out), "--quiet"])
    assert rc == 0, capsys.readouterr().err
    data = json.loads((out / "comparison.json").read_text())
    assert data["kind"] == "solid3d" and data["engine_result"]["lifted_and_held"], data["engine_result"]
    rec = np.load(out / "record.npz")
    hold = rec["phase"] == 3
    weight = data["weight"]
    fy = rec["finger_force"][hold][:, :, 1].mean(axis=0)
    assert fy.sum() == pytest.approx(weight, rel=0.03), (fy, weight)
    needed = weight / (2 * rec["finger_normal"][hold].mean(axis=0))
    assert (needed < data["mu"]).all(), needed
    assert data["engine_result"]["end"]["height_gain"] >= 0.5 * 0.002


def test_solid3d_export_loads_in_drake(plan3d, tmp_path):
    pytest.importorskip("pydrake")
    from fingerlift.engines import drake as D

    files = export_plan(plan3d, "drake", tmp_path / "export", timing=TIMING)
    assert {"scene.sdf", "object.vtk", "load.py", "trajectory.csv", "scene.json"} <= {f.name for f in files}
    scene = scene_from_plan(plan3d)
    _, plant, _, _, _ = D.build(scene, D.DrakeSettings(), tmp_path / "build")
    assert plant.deformable_model().num_bodies() == 1
    assert plant.num_bodies() == 1 + 1 + 2 * 3  # world, table, per fingertip two carriages and the tip
    vtk = (tmp_path / "export" / "object.vtk").read_text().split("\n")
    assert int(next(x for x in vtk if x.startswith("POINTS")).split()[1]) == len(scene.mesh.nodes)
    assert "<sphere><radius>" in (tmp_path / "export" / "scene.sdf").read_text()


@pytest.mark.slow  # about 16 s of processor time in Drake's FEM
def test_solid3d_lifted_and_held_in_drake(plan3d, tmp_path):
    """The same 3-D plan in Drake: held, the vertical finger forces carrying the weight within 3 %."""
    pytest.importorskip("pydrake")
    from fingerlift.engines.run import replay_plan

    data, _ = replay_plan(plan3d, "drake", tmp_path / "replay", "path", TIMING)
    assert data["engine_result"]["lifted_and_held"], data["engine_result"]
    rec = np.load(tmp_path / "replay" / "record.npz")
    hold = rec["phase"] == 3
    fy = rec["finger_force"][hold][:, :, 1].mean(axis=0)
    assert fy.sum() == pytest.approx(data["weight"], rel=0.03), (fy, data["weight"])
    assert (data["weight"] / (2 * rec["finger_normal"][hold].mean(axis=0)) < data["mu"]).all()


def test_solid3d_prediction_reads_the_plans_states(plan3d, tmp_path):
    """Our prediction of a 3-D plan from its states (interfaces: psi, displacement, forces,
    finger_contacts, table_contacts, slipping): each fingertip's force is the sum of its contact
    nodes' forces, the table's the sum of its nodes' vertical forces, the angle is the one between
    that force and the direction from the fingertip's centre to its contact, and the cone exit is
    the first state with a slipping node of a fingertip."""
    from fingerlift.engines.predict import predict

    data = json.loads((plan3d / "plan.json").read_text())
    obj = fl.Scenario.from_dict(data["scenario_input"]).build_object()
    nodes = np.asarray(obj.nodes)
    centres = np.asarray(data["finger_centres"])
    touch = [int(np.argmin(np.linalg.norm(nodes - c, axis=1))) for c in centres]  # nearest node to each tip
    bottom = np.flatnonzero(nodes[:, 1] < 1e-9)
    rng = np.random.default_rng()
    states = []
    for k, q in enumerate(data["path"]):
        forces = np.zeros_like(nodes)
        forces[touch[0]] = [k * 0.5, 0.02 * k, 0.0]
        forces[touch[1]] = [-k * 0.5, 0.03 * k, 0.01 * k]
        forces[bottom, 1] = rng.uniform(0.0, 0.01, len(bottom))
        states.append({"psi": q, "displacement": np.zeros_like(nodes).tolist(), "forces": forces.tolist(),
                       "finger_contacts": [[touch[0]], [touch[1]]] if k else [[], []],
                       "table_contacts": bottom.tolist(), "slipping": [touch[1]] if k == 2 else []})
    data["states"] = states
    (tmp_path / "plan.json").write_text(json.dumps(data))
    scene = scene_from_plan(tmp_path)
    p = predict(scene)["linear"]
    f = np.array([s["forces"] for s in states])
    assert np.allclose(p["finger_forces"][:, 0], f[:, touch[0]]) and np.allclose(p["finger_forces"][:, 1], f[:, touch[1]])
    assert np.allclose(p["table_force"], f[:, bottom, 1].sum(axis=1))
    assert p["fraction"].tolist() == pytest.approx([0.0, 5e-4 / 3.5e-3, 1.0])
    assert p["cone_exit"] == pytest.approx(1.0)
    for j in range(2):
        tip = centres[j] + np.reshape(data["path"][2], (2, 3))[j]
        n = (nodes[touch[j]] - tip) / np.linalg.norm(nodes[touch[j]] - tip)
        fj = f[2, touch[j]]
        assert p["angles"][2, j] == pytest.approx(np.arccos(fj @ n / np.linalg.norm(fj)), abs=1e-9)

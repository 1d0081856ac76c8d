"""MuJoCo: the rigid-body sanity case, exported files loading in MuJoCo, the CLI without MuJoCo."""

from __future__ import annotations

import csv

import numpy as np
import pytest
from boxes import box_scene
from conftest import EXAMPLES

from fingerlift.cli import main
from fingerlift.engines import scene as scene_mod
from fingerlift.engines.compare import engine_summary
from fingerlift.engines.run import export_plan
from fingerlift.engines.scene import scene_from_plan
from fingerlift.engines.timeline import Timing, total_time
from fingerlift.output import plan_and_write
import fingerlift as fl

mujoco = pytest.importorskip("mujoco")
from fingerlift.engines import mujoco as M  # noqa: E402

TIMING = Timing(speed=0.01, settle=0.2, extra_lift=0.004, hold=0.5)


def box_run(mu):
    scene = box_scene(mu)
    rec = M.replay(scene, M.MujocoSettings(), TIMING).arrays()
    return scene, rec, engine_summary(scene, rec, TIMING)


@pytest.fixture(scope="module")
def held_box():
    return box_run(0.8)


def test_box_held_where_coulomb_allows(held_box):
    """mu = 0.8: the squeeze presses hard enough that mu N exceeds W / 2 at each side; the box
    comes off the table with the fingertips and stays there during the hold."""
    scene, rec, summary = held_box
    hold = rec["phase"] == 3
    normal = rec["finger_normal"][hold].mean(axis=0)
    needed = scene.weight / (2 * normal)  # the friction coefficient Coulomb needs to hang the box
    assert (needed < 0.8).all(), needed
    assert summary["lifted_and_held"], summary
    # hanging: the fingertips carry the weight along +y (its split between two frictional
    # contacts is statically indeterminate; the soft contacts share it about evenly)
    fy = rec["finger_force"][hold][:, :, 1].mean(axis=0)
    assert fy.sum() == pytest.approx(scene.weight, rel=0.02), (fy, scene.weight)
    assert (fy > 0.3 * scene.weight).all(), fy
    assert abs(rec["table_force"][hold][:, 1]).max() <= 0.01 * scene.weight


def test_box_slips_at_half_the_needed_friction(held_box):
    """At half the friction the held run needed, the fingertips slide up the sides: the box stays on the table."""
    scene, rec, _ = held_box
    hold = rec["phase"] == 3
    needed = float((scene.weight / (2 * rec["finger_normal"][hold].mean(axis=0))).max())
    low, rec2, summary = box_run(0.5 * needed)
    assert not summary["lifted_and_held"], summary
    assert rec2["table_force"][-1, 1] > 0.5 * low.weight  # it is still (mostly) on the table
    lift = rec2["phase"] == 2
    assert (rec2["slip_speed"][lift].mean(axis=0) > 0.5 * TIMING.speed).all()  # sliding at the fingertips' speed


@pytest.fixture(scope="module", params=["ellipse_solid", "ellipse_hollow"])
def planned(request, tmp_path_factory):
    out = tmp_path_factory.mktemp(request.param) / "plan"
    plan_and_write(fl.load_scenario(EXAMPLES / f"{request.param}.toml"), out, figures=False)
    return out


def test_export_loads_in_mujoco(planned, tmp_path):
    files = export_plan(planned, "mujoco", tmp_path / "export", timing=TIMING)
    names = {f.name for f in files}
    assert {"model.xml", "trajectory.csv", "scene.json"} <= names
    scene = scene_from_plan(planned)
    model = mujoco.MjModel.from_xml_path(str(tmp_path / "export" / "model.xml"))
    fingers = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, f"finger{k}") for k in (1, 2)]
    assert min(fingers) >= 1
    if scene.kind == "solid":
        assert model.nflex == 1 and model.nflexvert == len(scene.mesh.nodes)
        assert model.nbody == 1 + 2 + len(scene.mesh.nodes)  # world, fingertips, one body per flex vertex
        assert model.nflexelem == len(scene.mesh.elements)
    else:
        assert model.nbody == 1 + 2 + len(scene.ring.centre)  # world, fingertips, one body per segment
    object_mass = model.body_mass.sum() - model.body_mass[fingers].sum()
    assert object_mass == pytest.approx(scene.mass, rel=1e-6)
    assert np.allclose(model.opt.gravity, [0.0, -9.81, 0.0])
    with open(tmp_path / "export" / "trajectory.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == round(total_time(scene, TIMING) / 1e-3) + 1
    end = np.array([[float(rows[-1][f"finger{k}_{a}"]) for a in "xyz"] for k in (1, 2)])
    assert np.allclose(end, scene.waypoints[-1] + [0.0, TIMING.extra_lift, 0.0], atol=1e-9)


def test_cli_names_the_extra_when_the_engine_is_missing(planned, tmp_path, monkeypatch, capsys):
    real = scene_mod.importlib.import_module

    def fake(name, *a):
        if name == "mujoco":
            raise ImportError(name)
        return real(name, *a)

    monkeypatch.setattr(scene_mod.importlib, "import_module", fake)
    rc = main(["export", str(planned), "--to", "mujoco", "--out", str(tmp_path / "x")])
    err = capsys.readouterr().err
    assert rc == 2 and "fingerlift[mujoco]" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "x").exists()


@pytest.mark.slow  # a minute of MuJoCo
def test_solid_goal_forces_agree(tmp_path):
    """The solid example's planned path in MuJoCo: at the goal the object hangs from the fingertips.

    Tolerances from the engine's model: the vertical components carry the weight (equilibrium,
    whatever the contact model: 3 % of the weight for the soft contacts' remaining table force
    and the lifting's inertia); the squeeze components come from the squeeze displacement times
    the stiffness, and the engine's linear tetrahedra on an interior mesh 10 times coarser
    (ENGINE_COARSENING) are stiffer than the planner's triangles, so they agree within 25 %.
    """
    from fingerlift.engines.compare import forces_at
    from fingerlift.engines.predict import predict

    out = tmp_path / "plan"
    plan_and_write(fl.load_scenario(EXAMPLES / "ellipse_solid.toml"), out, figures=False)
    scene = scene_from_plan(out)
    rec = M.replay(scene, M.MujocoSettings(), Timing()).arrays()
    ours = predict(scene)["linear"]["finger_forces"][-1]
    theirs = forces_at(rec, np.array([0.999]))[0]
    assert np.abs(theirs[:, 1] - ours[:, 1]).max() <= 0.03 * scene.weight, (theirs, ours)
    assert np.abs(np.abs(theirs[:, 0]) / np.abs(ours[:, 0]) - 1).max() <= 0.25, (theirs, ours)
    assert engine_summary(scene, rec, Timing())["lifted_and_held"]


@pytest.mark.slow  # a minute of planning and MuJoCo
def test_the_papers_plan_slips_where_the_exact_model_says(tmp_path):
    """The README's tour, step 6: the paper's planned path replayed in MuJoCo slips where our
    exact model's finger force leaves the mu cone (within 3 % of the path: the 2 % window over
    which the onset is measured, and the ring's chain of rigid segments), and is not held, as
    the plan's exact-mechanics warning says; the linear model alone would call it held."""
    from fingerlift.engines.run import replay_plan

    out = tmp_path / "paper"
    plan_and_write(fl.load_scenario(EXAMPLES / "paper_fig3.toml"), out, figures=False)
    data, _ = replay_plan(out, "mujoco", None, "path", Timing())
    exact, linear = data["prediction"]["exact"], data["prediction"]["linear"]
    assert linear["cone_exit"] is None and exact["cone_exit"] is not None
    onset = data["engine_result"]["slip_onset"]
    assert all(x is not None and abs(x - exact["cone_exit"]) <= 0.03 for x in onset), (onset, exact["cone_exit"])
    assert not data["engine_result"]["lifted_and_held"]

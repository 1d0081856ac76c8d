"""Drake: the rigid-body sanity case and the solid's export loading in Drake (skipped without Drake)."""

from __future__ import annotations

import numpy as np
import pytest
from boxes import box_scene
from conftest import EXAMPLES

import fingerlift as fl
from fingerlift.engines.compare import engine_summary
from fingerlift.engines.run import export_plan
from fingerlift.engines.scene import scene_from_plan
from fingerlift.engines.timeline import Timing
from fingerlift.output import plan_and_write

pytest.importorskip("pydrake")
from fingerlift.engines import drake as D  # noqa: E402

TIMING = Timing(speed=0.01, settle=0.1, extra_lift=0.004, hold=0.3)
#: a small squeeze: Drake's stiff box presses ~17 kN/m per millimetre of squeeze at each side
SQUEEZE = 2e-5


def box_run(mu):
    scene = box_scene(mu, squeeze=SQUEEZE, lift=0.002)
    rec = D.replay(scene, D.DrakeSettings(), TIMING).arrays()
    return scene, rec, engine_summary(scene, rec, TIMING)


@pytest.fixture(scope="module")
def held_box():
    return box_run(0.8)


@pytest.mark.slow  # Drake's FEM box: about a minute per run
def test_box_held_where_coulomb_allows(held_box):
    scene, rec, summary = held_box
    hold = rec["phase"] == 3
    fx = np.abs(rec["finger_force"][hold][:, :, 0]).mean(axis=0)
    needed = scene.weight / (2 * fx)
    assert (needed < 0.8).all(), needed
    assert summary["lifted_and_held"], summary
    fy = rec["finger_force"][hold][:, :, 1].mean(axis=0)
    assert fy.sum() == pytest.approx(scene.weight, rel=0.02), (fy, scene.weight)


@pytest.mark.slow
def test_box_slips_at_half_the_needed_friction(held_box):
    scene, rec, _ = held_box
    hold = rec["phase"] == 3
    needed = float((scene.weight / (2 * np.abs(rec["finger_force"][hold][:, :, 0]).mean(axis=0))).max())
    low, rec2, summary = box_run(0.5 * needed)
    assert not summary["lifted_and_held"], summary
    assert summary["end"]["height_gain"] < 0.5 * TIMING.extra_lift  # the fingertips slid up past it


@pytest.fixture(scope="module")
def solid_plan(tmp_path_factory):
    out = tmp_path_factory.mktemp("solid") / "plan"
    plan_and_write(fl.load_scenario(EXAMPLES / "ellipse_solid.toml"), out, figures=False)
    return out


def test_solid_export_loads_in_drake(solid_plan, tmp_path):
    from pydrake.all import AddMultibodyPlant, DiagramBuilder, MultibodyPlantConfig, Parser

    files = export_plan(solid_plan, "drake", tmp_path / "export", timing=TIMING)
    assert {"scene.sdf", "object.vtk", "load.py", "trajectory.csv", "scene.json"} <= {f.name for f in files}
    scene = scene_from_plan(solid_plan)
    builder = DiagramBuilder()
    plant, _ = AddMultibodyPlant(MultibodyPlantConfig(time_step=1e-3, discrete_contact_approximation="sap"), builder)
    Parser(plant).AddModels(str(tmp_path / "export" / "scene.sdf"))
    plant.Finalize()
    # world, table, and per fingertip two carriages and the tip
    assert plant.num_bodies() == 1 + 1 + 2 * 3
    assert plant.num_positions() == 6
    tips = [plant.GetBodyByName(f"finger{k}") for k in (1, 2)]
    assert all(b.default_mass() == pytest.approx(D.FINGER_MASS) for b in tips)
    # the deformable body: the mesh's node and tetrahedron counts, its mass rho V
    _, plant2, _, _, _ = D.build(scene, D.DrakeSettings(), tmp_path / "build")
    assert plant2.deformable_model().num_bodies() == 1
    vtk = (tmp_path / "export" / "object.vtk").read_text().split("\n")
    n_points = int(next(line for line in vtk if line.startswith("POINTS")).split()[1])
    n_cells = int(next(line for line in vtk if line.startswith("CELLS")).split()[1])
    assert (n_points, n_cells) == (len(scene.mesh.nodes), len(scene.mesh.elements))
    assert scene.mesh.volumes().sum() * scene.density == pytest.approx(scene.mass, rel=1e-9)
    rows = (tmp_path / "export" / "trajectory.csv").read_text().strip().splitlines()
    assert len(rows) - 1 == round(sum(TIMING.durations(scene.path_length).values()) / 1e-3) + 1


def test_ring_exports_to_drake_as_a_tube(tmp_path):
    """A ring becomes a thin-walled FEM tube: the wall's rows of nodes times the two faces of the
    depth, its volume the centre line's length times h w (to the wall's curvature), loaded by Drake."""
    out = tmp_path / "plan"
    plan_and_write(fl.load_scenario(EXAMPLES / "ellipse_hollow.toml"), out, figures=False)
    files = export_plan(out, "drake", tmp_path / "x", timing=TIMING)
    assert "object.vtk" in {f.name for f in files}
    scene = scene_from_plan(out)
    st = D.DrakeSettings()
    mesh = D.volume_mesh(scene, st)
    n = len(scene.ring.centre)
    assert len(mesh.nodes) == (st.ring_across + 1) * n * (st.ring_layers + 1)
    assert (mesh.volumes() > 0).all()
    assert mesh.volumes().sum() * scene.density == pytest.approx(scene.mass, rel=1e-2)
    _, plant, _, _, _ = D.build(scene, st, tmp_path / "build")
    assert plant.deformable_model().num_bodies() == 1


@pytest.mark.slow  # about 80 s of processor time in Drake's FEM
def test_solid_straight_squeeze_reaches_the_cone_where_we_say(solid_plan, tmp_path):
    """The solid example's straight squeeze in Drake (docs/engines.md, Validation): our stick/slip
    model puts a finger contact on the mu cone from the first touch (cone exit 0.000); Drake's
    fingertips press at the cone (friction use >= CONE_USE, SAP's friction regularised just inside
    it) from their first firm touch, within 0.1 of the path of ours; neither engine nor we slide
    by a quarter of the fingertips' travel before 0.15 of the path; along the part our model
    simulates, the finger forces agree within 3 % of the weight; the object is lifted and held."""
    from fingerlift.engines.run import replay_plan

    data, _ = replay_plan(solid_plan, "drake", tmp_path / "straight", "straight", Timing())
    ours, engine = data["prediction"]["linear"], data["engine_result"]
    assert ours["cone_exit"] == 0.0
    assert all(x is not None and abs(x - ours["cone_exit"]) <= 0.1 for x in engine["cone_onset"]), engine
    assert all(x is None or x > 0.15 for x in engine["slip_onset"] + ours["slide_onset"]), (engine, ours)
    assert ours["force_difference_max"] <= 0.03 * data["weight"], ours
    assert engine["lifted_and_held"], engine

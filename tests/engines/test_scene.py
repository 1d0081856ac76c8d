"""The engine-neutral scene of a plan folder, and the two commands' input errors (no engine needed)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import EXAMPLES

import fingerlift as fl
from fingerlift.cli import main
from fingerlift.constants import GRAVITY
from fingerlift.engines.scene import scene_from_plan
from fingerlift.errors import InputError
from fingerlift.output import plan_and_write


@pytest.fixture(scope="module")
def hollow_plan(tmp_path_factory):
    out = tmp_path_factory.mktemp("hollow") / "plan"
    plan_and_write(fl.load_scenario(EXAMPLES / "ellipse_hollow.toml"), out, figures=False)
    return out


def test_hollow_scene(hollow_plan):
    scene = scene_from_plan(hollow_plan)
    plan = json.loads((hollow_plan / "plan.json").read_text())
    sc = fl.load_scenario(EXAMPLES / "ellipse_hollow.toml")
    obj = sc.build_object()
    assert plan["scenario_input"] == sc.to_dict()
    assert scene.mass * GRAVITY == pytest.approx(obj.weight, rel=1e-12)
    # hinge stiffness: E I over the mean of the two segment lengths at every node
    k = scene.ring.hinge_stiffness(scene.bending_stiffness)
    ln = np.linalg.norm(np.diff(np.vstack([obj.nodes, obj.nodes[:1]]), axis=0), axis=1)
    assert k[5] == pytest.approx(obj.young * obj.depth * obj.wall ** 3 / 12 / (0.5 * (ln[4] + ln[5])))
    # each fingertip touches the wall's outer face at its finger node: centre r + h/2 from the node
    rest = np.asarray(plan["gravity_displacement"])
    for k, node in enumerate(plan["fingers"]):
        p = obj.nodes[node] + rest[node] + [0, obj.wall / 2]
        assert np.linalg.norm(scene.finger_start[k, :2] - p) == pytest.approx(scene.finger_radius + obj.wall / 2)
    # the waypoints are the path's Psi added to the start, the goal last
    assert np.allclose((scene.waypoints[-1] - scene.finger_start)[:, :2].ravel(), plan["goal"])
    straight = scene_from_plan(hollow_plan, motion="straight")
    assert len(straight.waypoints) == 2 and np.allclose(straight.waypoints[-1], scene.waypoints[-1])
    assert scene.fraction_of(scene.states).tolist() == pytest.approx(
        np.concatenate([[0], np.cumsum(np.linalg.norm(np.diff(scene.states, axis=0), axis=1))]) / scene.path_length)


def test_plan_without_scenario_input_needs_the_scenario(hollow_plan, tmp_path):
    data = json.loads((hollow_plan / "plan.json").read_text())
    del data["scenario_input"]
    (tmp_path / "plan.json").write_text(json.dumps(data))
    with pytest.raises(InputError, match="scenario_input"):
        scene_from_plan(tmp_path)
    scene = scene_from_plan(tmp_path, scenario_file=EXAMPLES / "ellipse_hollow.toml")
    assert scene.kind == "hollow"


@pytest.mark.parametrize("args, word", [
    (["export", "{plan}", "--to", "bullet"], "--to"),
    (["engine-replay", "{plan}", "--engine", "bullet"], "--engine"),
    (["engine-replay", "{plan}", "--engine", "mujoco", "--speed", "0"], "--speed"),
    (["export", "{missing}", "--to", "mujoco"], "plan.json"),
    (["export", "{plan}", "--to", "mujoco", "--motion", "zigzag"], "--motion"),
])
def test_bad_input_exits_2_with_one_line(hollow_plan, tmp_path, capsys, args, word):
    args = [a.format(plan=hollow_plan, missing=tmp_path / "none") for a in args]
    rc = main(args + ["--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert rc == 2, err
    assert word in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "out").exists()


@pytest.fixture(scope="module")
def solid_straight(tmp_path_factory):
    """A solid plan.json by hand: the solid example, its straight squeeze to (s, l) = (0.9, 2.0) mm
    (about its planned goal), and our prediction along it."""
    from fingerlift.engines.predict import predict
    from fingerlift.solid.space import SolidSpace

    sc = fl.load_scenario(EXAMPLES / "ellipse_solid.toml")
    space = SolidSpace.of(sc)
    goal = [9e-4, 2e-3]
    plan = {"kind": "solid", "feasible": True, "path": [[0.0, 0.0], [9e-4, 0.0], goal], "goal": goal,
            "finger_centres": space.start.centres.tolist(), "weight": float(space.model.weight),
            "basis": {"s": space.basis[:, 0].tolist(), "l": space.basis[:, 1].tolist()},
            "straight": {"feasible": False, "first_violation": [0.0, 0.0], "reason": "by hand"},
            "scenario_input": sc.to_dict()}
    folder = tmp_path_factory.mktemp("solid-straight")
    (folder / "plan.json").write_text(json.dumps(plan))
    scene = scene_from_plan(folder, motion="straight")
    return scene, predict(scene)["linear"]


def test_solid_straight_squeeze_slips_from_the_first_touch(solid_straight):
    """Lifting twice as fast as it squeezes, the straight squeeze asks the fingertips for more
    friction than mu at once: in our stick/slip model under the true cone a finger contact slips
    from the first touch, its force on the cone's edge (for the first tenth of the motion, before
    more nodes touch), never outside; the table carries the rest of the weight (vertical
    equilibrium)."""
    scene, p = solid_straight
    assert p["cone_exit"] == 0.0
    ang, f = np.abs(p["angles"]), np.linalg.norm(p["finger_forces"], axis=2)
    loaded = f > 1e-3 * scene.weight
    assert loaded[1:].all()
    assert (ang[loaded] <= np.arctan(scene.mu) + 1e-6).all()
    early = (p["fraction"] > 0) & (p["fraction"] <= 0.1)
    assert early.sum() >= 2 and np.allclose(ang[early], np.arctan(scene.mu), atol=1e-6)  # slipping: on the edge
    vertical = p["table_force"] + p["finger_forces"][:, :, 1].sum(axis=1)
    assert np.allclose(vertical, scene.weight, atol=1e-6 * scene.weight)
    assert p["lift_off"] is None or p["lift_off"] > 0
    assert 0 < p["valid_to"] <= 1
    # the contacts creep along the fingertips first, then slide (the engines' slip threshold)
    ratio = p["slip_ratio"]
    assert ratio[0].max() < 0.25 and all(x is None or 0 < x <= p["valid_to"] for x in p["slide_onset"])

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

"""The independent checker: it accepts the certifier's certificates and rejects tampered ones."""

from __future__ import annotations

import json
from functools import cache

import numpy as np

import fingerlift as fl
from fingerlift.certcheck import check, check_file
from fingerlift.cli import main
from fingerlift.hollow.certify import cell_boxes, certify
from fingerlift.hollow.cspace import HollowCSpace, PreparedRing
from fingerlift.hollow.goal import least_work_goal

from conftest import hollow_dict


RING = """
name = "ring-36"
[object]
kind = "hollow"
shape = "ellipse"
width = 0.164
height = 0.118
nodes = 36
wall = 0.0018
depth = 0.012
[material]
young = 5e7
density = 1000
[grasp]
mu = 0.8
kappa = 0.9
fingers = [{f1}, {f2}]
"""
PAIR = (18, 15)  # a placement of the 36-node ellipse with no path (about 700 cells)


def ring_scenario(path):
    """The 36-node ellipse with the fingers on PAIR, as a TOML file."""
    sc = fl.Scenario.from_dict(hollow_dict(object={"nodes": 36}))
    f1, f2 = (sc.outline[i].tolist() for i in PAIR)
    path.write_text(RING.format(f1=f1, f2=f2))
    return path


@cache
def certificate() -> str:
    """A failing placement of a 36-node ellipse, certified unreachable (as JSON text)."""
    sc = fl.Scenario.from_dict(hollow_dict(object={"nodes": 36}))
    obj = sc.build_object()
    g = sc.spec.grasp
    space = HollowCSpace.build(obj, PAIR, sc.support_nodes, g.mu, g.kappa, prepared=PreparedRing.of(obj, sc.support_nodes))
    v = certify(space, least_work_goal(space))
    assert v.verdict == "unreachable"
    return json.dumps(v.certificate.to_json())


def data():
    return json.loads(certificate())


def test_accepts_the_certifier_certificate():
    ok, msg = check(data())
    assert ok, msg


def test_rejects_a_removed_cell_that_is_partly_valid():
    d = data()
    kept_cell = d["kept"].pop()  # a kept cell (partly valid or holding rest or the goal), claimed invalid
    d["removed"].append([*kept_cell, 0, 0, 1.0])
    ok, msg = check(d)
    assert not ok and "not proven invalid" in msg


def test_rejects_a_missing_cell():
    d = data()
    d["removed"].pop(len(d["removed"]) // 2)
    ok, msg = check(d)
    assert not ok and "missing" in msg


def test_rejects_overlapping_cells():
    d = data()
    lev, i, j, k = d["kept"][0]
    d["kept"].append([lev + 1, 2 * i, 2 * j, 2 * k])
    assert not check(d)[0]


def test_rejects_a_goal_that_misses_the_goal_cells():
    """Moving the goal into the removed region: it lies in no kept cell."""
    d = data()
    P = np.array(d["P"])
    m, h = cell_boxes(np.array([c[:4] for c in d["removed"] if c[4] >= 0]))
    d["q_goal"] = (P @ m[0]).tolist()  # the centre of an invalid cell
    ok, msg = check(d)
    assert not ok


def test_rejects_changed_constraints():
    d = data()
    d["c"] = [x + 1.0 for x in d["c"]]  # every constraint more lenient: the removals no longer hold
    assert not check(d)[0]


def test_rejects_a_larger_claimed_box():
    d = data()
    d["box"] = 10 * d["box"]
    ok, msg = check(d)
    assert not ok and "half_width" in msg


def test_rejects_joined_groups():
    """Keeping every removed cell whose proof is a constraint: rest and the goal are then joined."""
    d = data()
    d["kept"] += [c[:4] for c in d["removed"]]
    d["removed"] = []
    ok, msg = check(d)
    assert not ok and "joins" in msg


def test_file_and_command_line(tmp_path):
    good = tmp_path / "certificate.json"
    good.write_text(certificate())
    assert check_file(good)[0] == 0
    assert main(["check-certificate", str(good)]) == 0
    bad = tmp_path / "tampered.json"
    d = data()
    d["removed"].pop()
    bad.write_text(json.dumps(d))
    assert main(["check-certificate", str(bad)]) == 1
    junk = tmp_path / "junk.json"
    junk.write_text("{not json")
    assert main(["check-certificate", str(junk)]) == 2
    assert main(["check-certificate", str(tmp_path / "missing.json")]) == 2
    other = tmp_path / "other.json"
    other.write_text(json.dumps({"format": "fingerlift-certificate/1", "U": 3}))
    assert check_file(other)[0] == 2


def test_independent_of_the_package():
    """The checker imports only the standard library."""
    import ast
    import inspect

    import fingerlift.certcheck as cc

    tree = ast.parse(inspect.getsource(cc))
    names = {a.name.split(".")[0] for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names}
    names |= {n.module.split(".")[0] for n in ast.walk(tree) if isinstance(n, ast.ImportFrom) and n.level == 0}
    assert names <= {"json", "sys", "fractions", "__future__"}
    assert not any(isinstance(n, ast.ImportFrom) and n.level > 0 for n in ast.walk(tree))


def test_certify_command(tmp_path):
    scenario = ring_scenario(tmp_path / "fail.toml")
    assert main(["certify", str(scenario), "--out", str(tmp_path / "out")]) == 0
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["verdict"] == "unreachable"
    assert main(["check-certificate", str(tmp_path / "out" / "certificate.json")]) == 0
    assert main(["certify", str(scenario), "--out", str(tmp_path / "o2"), "--box", "-1"]) == 2

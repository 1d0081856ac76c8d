"""The 3-D examples' numbers (docs/plan3d.md, "The examples, planned").

``benchmarks/examples3d.py`` plans the four examples of ``examples/solid3d/`` and prints one row
each; its rows at full precision go to ``benchmarks/data/examples3d.json`` (the examples planned to
the end so far). The fast tests check that the page's table is the table of those rows and the row
of a hand-made plan.json; the slow ones plan each stored example again in this process
(``fingerlift.solid3d.plan.plan_solid3d``, the scenario's seed) and compare: feasibility, the
refusal's reason and the straight squeeze's verdict exactly, the goal (s, l) to 1e-2 of |Phi*|,
the work to 1e-2 relative, and the counts (path vertices, contact points per finger, slipping
points) exactly. Exact counts assume that the contact solver's decisions (in contact, sticking or
slipping) are made with tolerances relative to the forces and do not flip on round-off; that is
not shown here.
"""

from __future__ import annotations

import importlib.util
import json
import re

import numpy as np
import pytest
from conftest import ROOT

spec = importlib.util.spec_from_file_location("examples3d_bench", ROOT / "benchmarks" / "examples3d.py")
bench = importlib.util.module_from_spec(spec)
spec.loader.exec_module(bench)

REFERENCE = ROOT / "benchmarks" / "data" / "examples3d.json"


def reference() -> dict:
    """The stored rows (name -> row); none until the examples have been planned to the end."""
    return json.loads(REFERENCE.read_text(encoding="utf-8")) if REFERENCE.is_file() else {}


def test_the_pages_table_is_the_stored_rows():
    """docs/plan3d.md shows exactly the table benchmarks/examples3d.py prints from the stored rows."""
    text = (ROOT / "docs" / "plan3d.md").read_text(encoding="utf-8")
    m = re.search(r"<!-- table: examples3d -->\n(.*?)\n<!-- end table -->", text, flags=re.S)
    assert m, "docs/plan3d.md has no examples3d table"
    assert m.group(1).strip() == bench.table(reference()).strip()
    assert set(reference()) <= set(bench.EXAMPLES)


def test_row_reads_a_plan():
    """The row of a hand-made plan.json: counts, units (mm, mJ) and the refusal's fallbacks."""
    contact = lambda f, mode: {"finger": f, "nodes": [1], "weights": [1.0], "force": [0, 0, 0], "mode": mode}  # noqa: E731
    plan = {"scenario": "x", "feasible": True, "reason": None, "goal_phi": [0.002, 0.003, 0.0],
            "goal_estimate": {"work": 1e-4, "contacts": [[1, 2], [3]]}, "work": 2e-4,
            "path_phi": [[0, 0, 0], [0.002, 0, 0], [0.002, 0.003, 0]],
            "straight": {"feasible": False, "reason": "leaves"}, "rounds": [{"found_by": "rrt", "iterations": 7}],
            "stats": {"motions": 3, "cpu": {"model": 1.0, "planning": 2.5}},
            "states": [{"contacts": []}, {"contacts": [contact(0, "stick"), contact(0, "slip"), contact(1, "stick"),
                                                       contact(-1, "stick")]}]}
    r = bench.row(plan, {"user": 4.0, "sys": 0.5})
    assert r["s"] == pytest.approx(2.0) and r["l"] == pytest.approx(3.0)
    assert r["work"] == pytest.approx(0.2) and r["estimate_work"] == pytest.approx(0.1)
    assert (r["vertices"], r["turns"], r["straight"]) == (3, 1, False)
    assert (r["patch"], r["slip"], r["patch_from"]) == ([2, 1], [1, 0], "replay")
    assert r["cpu"] == pytest.approx(4.5) and r["cpu_stages"] == pytest.approx(3.5)
    plan.update(feasible=False, reason="no", work=None, path_phi=[])
    r = bench.row(plan)
    assert (r["patch"], r["slip"], r["patch_from"], r["work"], r["turns"]) == ([2, 1], None, "estimate", None, None)


@pytest.mark.slow
@pytest.mark.parametrize("name", list(reference()))
def test_example_plans_as_the_table_says(name):
    """Plan the example again (minutes of CPU each) and compare with its stored row.

    The goal and the work to 1e-2: a plan's states are tracked with adaptive steps under a 2e-3
    force error control, and two runs of the potato's plan by the same code differed in its second
    round's goal by 3e-3 of |Phi*| and in the work by 1.4e-4 (the round-off of the two processes
    accepting a step differently)."""
    from fingerlift.scenario import load_scenario
    from fingerlift.solid3d.plan import plan_solid3d

    want = reference()[name]
    got = bench.row(plan_solid3d(load_scenario(bench.scenario_path(name))).to_json())
    assert got["feasible"] == want["feasible"] and got["reason"] == want["reason"]
    assert got["straight"] == want["straight"]
    if want["s"] is None:
        assert got["s"] is None
    else:
        scale = float(np.hypot(want["s"], want["l"]))
        assert abs(got["s"] - want["s"]) <= 1e-2 * scale and abs(got["l"] - want["l"]) <= 1e-2 * scale
    for key in ("work", "estimate_work"):
        if want[key] is None:
            assert got[key] is None, key
        else:
            assert got[key] == pytest.approx(want[key], rel=1e-2), key
    for key in ("vertices", "turns", "patch", "patch_from", "slip"):
        assert got[key] == want[key], key

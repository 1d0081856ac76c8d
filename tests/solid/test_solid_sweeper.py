"""The solid sweep backend (:class:`fingerlift.solid.sweeper.SolidSweeper`): its trial rows are the
placement's own plans, and placements where the fingertips cannot touch are excluded."""

from __future__ import annotations

from pathlib import Path

import fingerlift as fl
from fingerlift.plan import plan
from fingerlift.sweep import SweepOptions, placement_scenario, placements, read_exclusions, read_rows, run_sweep, trial_seed


def test_solid_sweep_rows_agree_with_plan(tmp_path):
    """Solids: a coarse sponge; rows are single plan() runs, impossible contacts are excluded."""
    solid = fl.load_scenario(Path(__file__).resolve().parents[2] / "examples" / "ellipse_solid.toml")
    solid = solid.replace(object={"nodes": 26}, planner={"max_iterations": 20})
    store = tmp_path / "solid.sqlite"
    run_sweep(solid, store, SweepOptions(stride=6, trials=2))
    rows, ex = read_rows(store), read_exclusions(store)
    assert {(r["finger1"], r["finger2"]) for r in rows} | {(e["finger1"], e["finger2"]) for e in ex} == \
        set(placements(solid, 6))
    assert "contact" in {e["rule"] for e in ex} and any(r["planned"] for r in rows)
    for r in rows[::3]:
        pair = (r["finger1"], r["finger2"])
        p = plan(placement_scenario(solid, pair), trial_seed(solid, pair, r["trial"]))
        assert (r["planned"], r["straight"], r["work"]) == (int(p.feasible), int(p.straight["feasible"]), p.work)
        assert [r[c] for c in ("goal_1x", "goal_1y", "goal_2x", "goal_2y")] == (p.space.basis @ p.goal.phi).tolist()
        assert r["straight_work"] is None and (r["min_margin"] is not None) == p.feasible

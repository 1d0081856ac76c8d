"""Quasi-static replay: direct solves agree with the reduced model; work and lift-off."""

import numpy as np
import pytest


def test_replay_agrees_with_the_reduced_model(ellipse_plan):
    rep = ellipse_plan.replay
    assert rep.force_mismatch < 1e-8
    assert all(s.residual < 1e-9 for s in rep.states)
    assert rep.min_support_force > -1e-8
    assert rep.min_margin > -1e-7  # rad: the goal sits on a cone edge


def test_replay_work_is_the_integral_of_force_along_the_path(ellipse_plan):
    p = ellipse_plan
    last = [s for s in p.replay.states if s.phase == "path"][-1]
    assert np.allclose(last.psi, p.goal.psi)
    # trapezoid rule over the replayed states equals 1/2 Psi^T C1 Psi: the system is conservative
    assert last.work == pytest.approx(p.goal.work, rel=1e-8)
    works = [s.work for s in p.replay.states if s.phase == "path"]
    assert works[0] == 0.0


def test_replay_states_cover_every_segment(ellipse, ellipse_plan):
    rep = ellipse_plan.replay
    n_seg = len(ellipse_plan.path.path) - 1
    per = ellipse.spec.replay.states_per_segment
    segs = [s.segment for s in rep.states if s.phase == "path"]
    assert sorted(set(segs)) == list(range(n_seg))
    assert len(segs) == n_seg * (per - 1) + 1


def test_hanging_object_is_lifted_rigidly_by_the_fingers(ellipse, ellipse_plan):
    rep = ellipse_plan.replay
    hang = [s for s in rep.states if s.phase == "hang"]
    goal_state = [s for s in rep.states if s.phase == "path"][-1]
    assert len(hang) == ellipse.spec.replay.hang_states
    h = ellipse.spec.replay.hang
    W = ellipse_plan.space.weight
    top = hang[-1]
    # same forces as at lift-off, the whole shape raised by the lift
    assert np.abs(top.finger_forces - goal_state.finger_forces).max() < 1e-8 * W
    assert np.allclose(top.shape, goal_state.shape + np.array([0, h]), atol=1e-9)
    assert top.shape[:, 1].min() == pytest.approx(h, abs=1e-6)
    assert top.finger_forces[:, 1].sum() == pytest.approx(W, rel=1e-8)


def test_a_zero_force_state_has_no_cone_angle(ellipse_plan):
    first, second = ellipse_plan.replay.states[:2]
    assert np.allclose(first.psi, 0) and np.isnan(first.angles).all() and np.isnan(first.margins).all()
    assert np.isfinite(second.margins).all()  # a finger pushes once Psi != 0
    assert np.isfinite(ellipse_plan.replay.min_margin)


def test_a_long_replay_reports_progress(ellipse, ellipse_plan, monkeypatch):
    import fingerlift.hollow.replay as replay_module

    lines = []
    replay_module.replay(ellipse.build_object(), ellipse_plan.space, ellipse_plan.path.path, 20, progress=lines.append)
    assert lines == []  # a short replay is quiet
    monkeypatch.setattr(replay_module, "PROGRESS_STATES", 40)
    replay_module.replay(ellipse.build_object(), ellipse_plan.space, ellipse_plan.path.path, 20, progress=lines.append)
    assert len(lines) >= 5 and lines[0].startswith("replaying: ") and lines[-1].endswith("states")

"""Area contact in a solid plan (Section IV): the graded example's patches and slipping nodes.

The plan of ``examples/ellipse_solid_area.toml`` goes through the independent state checker
(equilibrium, no penetration, Coulomb cones, stick/slip consistency) at every reported state,
and the checks are shown to be exercised: multi-node patches and slipping nodes are present.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from solid_checker import check_plan

import fingerlift as fl
from fingerlift.solid.plan import plan_solid

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "ellipse_solid_area.toml"


@pytest.fixture(scope="module")
def area_plan():
    import fingerlift.solid.plan as plan_module

    scenario = fl.load_scenario(EXAMPLE)
    result = plan_solid(scenario)
    # the plan.json without its exact-mechanics report (tested in test_solid_exact_check.py; on this
    # 1,666-node mesh it costs more than the plan): the checker reads only the linear states
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(plan_module, "nonlinear_report", lambda plan: None)
        data = json.loads(json.dumps(result.to_json()))
    return scenario, result, data


def test_the_graded_example_plans_and_passes_the_checker_at_every_state(area_plan):
    scenario, result, data = area_plan
    assert result.feasible, result.reason
    check_plan(data, scenario.build_object(), scenario.spec.replay.states_per_segment)


def test_patches_span_at_least_five_nodes_per_finger_at_the_goal(area_plan):
    _, result, data = area_plan
    goal = data["states"][-1]
    assert goal["phi"] == data["goal"] and goal["table_contacts"] == []
    sizes = [len(c) for c in goal["finger_contacts"]]
    assert min(sizes) >= 5, sizes
    # each patch is a contiguous arc of boundary nodes
    nb = result.space.model.nb
    for c in goal["finger_contacts"]:
        gaps = np.diff(sorted(c))
        assert np.all(gaps == 1) or sorted(np.diff(sorted((np.asarray(c) + nb // 2) % nb))) == [1] * (len(c) - 1)


def test_some_nodes_slip_along_the_plan_and_the_checker_sees_them(area_plan):
    _, result, data = area_plan
    slipping = [s["slipping"] for s in data["states"]]
    assert any(slipping), "no node slips anywhere along the plan"
    # at some state a patch sticks in part and slips in part (partial slip)
    partial = [s for s in data["states"] for c in s["finger_contacts"]
               if set(s["slipping"]) & set(c) and set(c) - set(s["slipping"])]
    assert partial
    # slipping nodes carry forces exactly on their cone edge (what the checker verifies)
    st = partial[0]
    assert any(len(c) >= 3 for c in st["finger_contacts"])


def test_patch_figures_draw_only_the_categories_present(area_plan, tmp_path):
    import matplotlib.pyplot as plt
    from PIL import Image

    from fingerlift.viz.solid import animation_patch, draw_state, figure_patch

    _, result, _ = area_plan
    png = figure_patch(result, tmp_path / "patch.png")
    gif = animation_patch(result, tmp_path / "patch.gif", max_frames=4)
    assert png.stat().st_size > 10_000 and Image.open(gif).n_frames == 4
    # the start: nothing slips, so the legend has no "slipping" entry; the goal has one
    for rep, want in ((result.states[0], False), (result.states[-1], True)):
        fig, ax = plt.subplots()
        draw_state(ax, result, rep, 1e-3, "")
        labels = [t.get_text() for t in ax.get_legend().get_texts()]
        assert ("slipping" in labels) == want and ("slipping" in labels) == bool(len(rep.state.slipping))
        plt.close(fig)


def _inside(points, ax) -> bool:
    (x0, x1), (y0, y1) = sorted(ax.get_xlim()), sorted(ax.get_ylim())
    p = np.atleast_2d(points)
    return bool(np.any((p[:, 0] >= x0) & (p[:, 0] <= x1) & (p[:, 1] >= y0) & (p[:, 1] <= y1)))


def test_zoomed_patch_panels_name_only_what_the_window_shows(area_plan):
    """A zoomed panel's legend has no ghost entries: every labelled marker set, fingertip and
    cone it names has something inside the window (the table nodes lie far outside a fingertip's
    patch window, so "on the table" must not be listed there)."""
    import matplotlib.pyplot as plt
    from matplotlib.patches import Circle

    from fingerlift.viz.solid import draw_state, patch_window

    _, result, _ = area_plan
    rep = result.states[0]  # at rest: table nodes carry the weight, the fingertips only touch
    assert len(rep.state.table_nodes)
    for j in range(2):
        fig, ax = plt.subplots()
        draw_state(ax, result, rep, 1e-3, "", zoom=patch_window(result, rep, j))
        labels = {t.get_text() for t in ax.get_legend().get_texts()}
        assert "on the table" not in labels and "fingertip" in labels
        for art in ax.lines + ax.patches:
            label = art.get_label()
            if label not in labels:
                continue
            if isinstance(art, Circle):
                c, r = np.asarray(art.center), art.radius
                xs, ys = np.clip(c[0], *sorted(ax.get_xlim())), np.clip(c[1], *sorted(ax.get_ylim()))
                assert np.hypot(xs - c[0], ys - c[1]) <= r, label
            elif hasattr(art, "get_xy"):
                assert _inside(art.get_xy(), ax), label
            elif len(art.get_xydata()):  # empty lines are the arrows' legend proxies
                assert _inside(art.get_xydata(), ax), label
        plt.close(fig)

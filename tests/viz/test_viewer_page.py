"""The viewer page as written, without a browser: one self-contained file under its size limit,
Bokeh's licence kept, units on every axis, no legend entry for a layer that draws nothing, and
the state data it carries equal to the plan's replay."""

from __future__ import annotations

import re

import numpy as np
import pytest

pytest.importorskip("bokeh")

from bokeh.models import ColumnDataSource, CustomJS, Plot, Slider  # noqa: E402

import fingerlift as fl  # noqa: E402
from fingerlift.viz.viewer import hollow, write_plan_viewer  # noqa: E402
from fingerlift.viz.viewer.page import Layers, arrows, cone_patches  # noqa: E402


@pytest.fixture(scope="module")
def layout(ellipse_plan):
    return hollow.build(ellipse_plan)


def test_the_page_is_one_file_that_fetches_nothing(ellipse_plan, tmp_path):
    page = write_plan_viewer(ellipse_plan, tmp_path)
    text = page.read_text(encoding="utf-8")
    assert page.stat().st_size < 5e6
    assert not re.search(r"<script[^>]+src=", text) and "<link" not in text and "<iframe" not in text
    assert "Bokeh Contributors" in text and "Redistribution and use in source and binary forms" in text


def test_every_axis_has_a_unit(layout):
    plots = list(layout.select({"type": Plot}))
    assert len(plots) == 4
    for plot in plots:
        for axis in (*plot.xaxis, *plot.yaxis):
            assert re.search(r"\((mm|N|deg|1)\)", axis.axis_label or ""), (plot.title.text, axis.axis_label)


def test_no_legend_entry_names_an_empty_layer(layout):
    player = next(cb for cb in layout.select({"type": CustomJS}) if "frames" in cb.args) if list(
        layout.select({"type": Slider})) else None
    if player is None:  # no player: every source is static
        player = CustomJS(args=dict(sources=[], frames=[]))
    frames = dict(zip(player.args["sources"], player.args["frames"]))
    for plot in layout.select({"type": Plot}):
        for legend in plot.legend:
            for item in legend.items:
                srcs = [r.data_source for r in item.renderers]
                drawn = any(len(next(iter(f.values()))) for s in srcs if s in frames for f in frames[s])
                drawn |= any(len(next(iter(s.data.values()))) for s in srcs if s not in frames)
                assert drawn, item.label


def test_the_frames_are_the_replayed_states(layout, ellipse_plan):
    shape = next(s for s in layout.select({"type": ColumnDataSource}) if s.name == "deformed")
    player = next(cb for cb in layout.select({"type": CustomJS}) if "frames" in cb.args)
    frames = player.args["frames"][player.args["sources"].index(shape)]
    states = ellipse_plan.replay.states
    assert len(frames) == len(states) == len(player.args["texts"]) == len(player.args["positions"])
    for f, st in zip(frames, states):
        assert np.allclose(f["x"][:-1] / 1e3, st.shape[:, 0], rtol=0, atol=1e-12)
        assert np.allclose(f["y"][:-1] / 1e3, st.shape[:, 1], rtol=0, atol=1e-12)
    # the cursor positions are the distance travelled in C-space (mm), increasing
    assert np.all(np.diff(player.args["positions"]) >= 0)


def test_cones_open_along_the_normal_with_their_half_angle():
    d = cone_patches(np.array([[0.0, 0.0]]), np.array([[0.0, 2.0]]), 0.5, 0.1)
    x, y = d["xs"][0], d["ys"][0]
    assert np.allclose([x[0], y[0]], 0)
    assert np.allclose(y[1:], 100.0)  # 0.1 m along the normal, in mm
    assert np.allclose(np.abs(x[1:]) / y[1:], 0.5)  # tan of the half-angle
    assert cone_patches(np.zeros((1, 2)), np.zeros((1, 2)), 0.5, 0.1) == {"xs": [], "ys": []}


def test_arrows_are_drawn_to_scale_and_tiny_ones_left_out():
    d = arrows(np.array([[0.0, 0.0], [1.0, 0.0]]), np.array([[0.0, 2.0], [1e-12, 0.0]]), 0.01, floor=1e-9)
    assert np.allclose(d["y1"], [20.0]) and np.allclose(d["f"], [2.0]) and len(d["x0"]) == 1
    assert Layers().sources == []


def test_a_ring_without_a_plan_is_drawn_at_rest_without_a_player(ellipse):
    plan = fl.plan(ellipse.replace(grasp={"mu": 0.05}))  # no lift-off state inside the cones
    assert not plan.feasible and plan.replay is None
    layout = hollow.build(plan)
    assert [p.name for p in layout.select({"type": Plot})] == ["object-figure"]
    assert list(layout.select({"type": Slider})) == []
    test_no_legend_entry_names_an_empty_layer(layout)
    labels = {item.label.value for p in layout.select({"type": Plot}) for leg in p.legend for item in leg.items}
    assert "support force" in labels and "finger force" not in labels and not any("path" in x for x in labels)

"""The viewer page of a 3-D plan (fingerlift.viz.viewer.solid3d) as written, without a browser:
one frame per state in every layer, the faces and contact points those of the figures, units on
every axis, no legend entry for a layer that draws nothing in any state."""

from __future__ import annotations

import re

import numpy as np
import pytest

pytest.importorskip("bokeh")

from bokeh.models import ColumnDataSource, CustomJS, Plot, Slider  # noqa: E402
from frames3d_cases import hand_made  # noqa: E402

from fingerlift.viz import plan3d  # noqa: E402
from fingerlift.viz.viewer import solid3d  # noqa: E402


@pytest.fixture(scope="module")
def frames():
    return hand_made(slipping=True)


@pytest.fixture(scope="module")
def layout(frames):
    return solid3d.build_frames(frames)


def player_of(layout):
    return next(cb for cb in layout.select({"type": CustomJS}) if "frames" in cb.args)


def test_every_layer_has_one_frame_per_state(layout, frames):
    player = player_of(layout)
    n = len(frames.states)
    assert all(len(f) == n for f in player.args["frames"])
    assert len(player.args["texts"]) == len(player.args["positions"]) == n
    (slider,) = layout.select({"type": Slider})
    assert slider.end == n - 1


def test_the_points_are_the_states_contacts(layout, frames):
    """The front view's sticking and slipping points are each state's, at the figures' positions."""
    player = player_of(layout)
    by_name = {s.name: f for s, f in zip(player.args["sources"], player.args["frames"]) if s.name}
    mag = plan3d.magnification(frames)
    for k, st in enumerate(frames.states):
        u = plan3d.shown_shape(frames, st, mag)[1]
        x = st.points(frames.nodes, u) * 1e3
        for name, mask in (("stick-0", (st.finger >= 0) & ~st.slip), ("slip-0", (st.finger >= 0) & st.slip),
                           ("table-0", st.finger < 0)):
            f = by_name[name][k]
            assert np.allclose(f["x"], x[mask, 0], rtol=0, atol=1e-9) and np.allclose(f["y"], x[mask, 1], rtol=0,
                                                                                          atol=1e-9)
        faces = by_name["faces-0"][k]
        assert len(faces["xs"]) == len(faces["color"]) > 0


def test_every_axis_has_a_unit(layout):
    plots = list(layout.select({"type": Plot}))
    assert len(plots) == 6  # three views, the margins, the table force and (s, l)
    for plot in plots:
        for axis in (*plot.xaxis, *plot.yaxis):
            assert re.search(r"\((mm|N|deg)\)", axis.axis_label or ""), (plot.title.text, axis.axis_label)


def test_no_legend_entry_names_an_empty_layer(layout):
    player = player_of(layout)
    frames = dict(zip(player.args["sources"], player.args["frames"]))
    labels = set()
    for plot in layout.select({"type": Plot}):
        for legend in plot.legend:
            for item in legend.items:
                srcs = [r.data_source for r in item.renderers]
                drawn = any(len(next(iter(f.values()))) for s in srcs if s in frames for f in frames[s])
                drawn |= any(len(next(iter(s.data.values()))) for s in srcs if s not in frames)
                assert drawn, item.label
                labels.add(item.label.value)
    assert {"sticking", "slipping", "on the table"} <= labels


def test_without_slipping_there_is_no_slipping_entry():
    layout = solid3d.build_frames(hand_made(slipping=False))
    labels = {item.label.value for plot in layout.select({"type": Plot}) for lg in plot.legend for item in lg.items}
    assert "slipping" not in labels and "sticking" in labels


def test_the_page_is_one_file_that_fetches_nothing(tmp_path, layout):
    from fingerlift.viz.viewer.page import save_page

    assert any(s.name == "faces-2" for s in layout.select({"type": ColumnDataSource}))
    page = save_page(layout, tmp_path / "index.html", "3-D")
    text = page.read_text(encoding="utf-8")
    assert page.stat().st_size < 5e6
    assert not re.search(r"<script[^>]+src=", text) and "<link" not in text


@pytest.mark.slow
def test_the_3d_page_plays_in_a_browser(tmp_path, layout, frames):
    """In headless Chromium: the page loads offline with no error, the slider's last state shows
    the goal's line and hides the table contacts' legend entry (lifted), which state 1 shows."""
    from test_viewer import legend_visible, model_js, open_clean, slider_tap

    from fingerlift.viz.viewer import browser as chromium
    from fingerlift.viz.viewer.page import save_page

    if chromium.missing() is not None:
        pytest.skip(chromium.missing())
    page = save_page(solid3d.build_frames(frames), tmp_path / "index.html", "3-D")
    with chromium.Browser() as browser:
        open_clean(browser, page)
        assert legend_visible(browser)["on the table"]
        value = slider_tap(browser, 0.9)
        assert value == len(frames.states) - 1
        info = browser.js(f"return {model_js('state-info')}.text")
        assert f"state {value + 1} of {value + 1}" in info and "at the goal" in info
        assert not legend_visible(browser)["on the table"]
        assert [e for e in browser.console() if e["level"] == "SEVERE"] == []


def test_cylindrical_fingertips_are_drawn_as_cylinders():
    """Fingertips along z: circles in the front view (seen along the axis), two edges each in the
    side and top views, and no circle there."""
    fr = hand_made()
    fr.axes = ((0.0, 0.0, 1.0), (0.0, 0.0, 1.0))
    player = player_of(solid3d.build_frames(fr))
    frames = player.args["frames"]
    by_kind = {}
    for k, view in enumerate(solid3d.VIEWS):
        f = [solid3d.view_frame(fr, st, view, 1.0, 1.0, 1.0) for st in fr.states]
        by_kind[k] = f
    assert all(len(f["tips"]["x"]) + len(f["tips_behind"]["x"]) == 2 and len(f["tip_edges"]["x0"]) == 0
               for f in by_kind[0])
    for k in (1, 2):
        assert all(len(f["tips"]["x"]) + len(f["tips_behind"]["x"]) == 0 and len(f["tip_edges"]["x0"]) == 4
                   for f in by_kind[k])
    assert len(frames[0]) == len(fr.states)


def test_the_page_shows_the_trust_report(frames):
    """The trust report below the plots: the checker's verdict, the worst margin with where it is and
    the table forces, from plan.json's ``trust``; a failing state is named; without a replay, a note."""
    from bokeh.models import Div

    trust = {"checker": "fingerlift.solid3d.checker", "states": 12, "passed": 11, "failures": 1,
             "failed": [{"segment": 1, "state": 3, "error": "equilibrium residual 0.1 N"}], "ok": False,
             "worst_margin_deg": 2.5, "worst_margin_at": {"segment": 0, "state": 2, "finger": 2, "psi": [0.0] * 6},
             "table_force_max": 0.2, "table_force_goal": 0.0, "weight": 0.2}
    layout = solid3d.build_frames(frames, None, trust)
    (div,) = [d for d in layout.select({"type": Div}) if d.name == "trust-report"]
    text = div.text
    assert "1 of 12 tracked states of the replay fail" in text and "equilibrium residual 0.1 N" in text
    assert "2.500 deg (fingertip 2, segment 1, tracked state 2)" in text
    assert "0.2 N (100.0% of the weight)" in text
    ok = dict(trust, passed=12, failures=0, failed=[], ok=True)
    assert "all 12 tracked states of the replay pass" in solid3d.trust_html(ok)
    assert "no replayed states" in solid3d.trust_html(None)

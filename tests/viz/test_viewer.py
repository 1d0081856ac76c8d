"""The viewer pages (index.html) in a real browser: headless Chromium driven by Selenium.

The pages of the example plan (examples/ellipse_hollow.toml), the solid area example
(examples/ellipse_solid_area.toml) and a small sweep report (written by `fingerlift report`'s
writer); each page must load offline with no console error and no network request, the slider
must change the drawn state (the data and the pixels), the play button must advance it, a
legend must not name a layer that draws nothing, and a click on the sweep map must show that
placement. One browser session serves every test; each example is planned once.
"""

from __future__ import annotations

import io
import re
import time
from pathlib import Path

import numpy as np
import pytest

import fingerlift as fl
from fingerlift.viz.viewer import browser as chromium
from fingerlift.viz.viewer import write_plan_viewer

ROOT = Path(__file__).resolve().parents[2]
EXAMPLES = ROOT / "examples"
NETWORK = re.compile(r"^(https?|wss?|ftp):", re.I)

pytestmark = pytest.mark.skipif(chromium.missing() is not None,
                                reason=f"no browser for the viewer tests: {chromium.missing()}")


@pytest.fixture(scope="module")
def browser():
    with chromium.Browser() as b:
        yield b


@pytest.fixture(scope="module")
def hollow_page(ellipse_plan, tmp_path_factory):
    # the session's plan of the example; `fingerlift plan` writing index.html: tests/test_cli.py
    return ellipse_plan, write_plan_viewer(ellipse_plan, tmp_path_factory.mktemp("viewer"))


@pytest.fixture(scope="module")
def solid_page(tmp_path_factory):
    plan = fl.plan(fl.load_scenario(EXAMPLES / "ellipse_solid_area.toml"))
    return plan, write_plan_viewer(plan, tmp_path_factory.mktemp("viewer"))


@pytest.fixture(scope="module")
def sweep_page(tmp_path_factory):
    from fingerlift.sweep import run_sweep
    from fingerlift.sweep.report import write_report
    from fingerlift.sweep.rows import SweepOptions

    from rings import ring_toml

    folder = tmp_path_factory.mktemp("viewer")
    toml = folder / "small.toml"
    toml.write_text(ring_toml(mu=0.5))
    store = folder / "small.sqlite"
    run_sweep(fl.load_scenario(toml), store, SweepOptions(stride=2, trials=1))
    write_report(store, folder / "report", csv=False)
    return folder / "report" / "index.html"


def open_clean(browser, page: Path) -> None:
    """Open ``page``; it must load with no console error and request nothing from the network."""
    browser.open(page)
    time.sleep(0.3)  # let late errors of the first draw arrive
    errors = [e["message"] for e in browser.console() if e["level"] == "SEVERE"]
    assert errors == []
    assert [u for u in browser.requests() if NETWORK.match(u)] == []


def model_js(name: str) -> str:
    return f"Bokeh.documents[0].get_model_by_name('{name}')"


def rect_of(browser, name: str) -> list:
    """Viewport rectangle (left, top, width, height) of the view of the model named ``name``."""
    return browser.js(f"const r = Bokeh.index.find_one({model_js(name)}).el.getBoundingClientRect();"
                      "return [r.left, r.top, r.width, r.height];")


def pixels(browser, rect) -> np.ndarray:
    from PIL import Image

    img = np.asarray(Image.open(io.BytesIO(browser.driver.get_screenshot_as_png())).convert("RGB"), float)
    scale = img.shape[1] / browser.js("return window.innerWidth")
    x, y, w, h = (int(round(v * scale)) for v in rect)
    return img[y:y + h, x:x + w]


def outline_of_state(browser) -> list:
    return browser.js("const d = Bokeh.documents[0]; const out = [];"
                      "for (const m of d.all_models) if (m.name === 'deformed') out.push(Array.from(m.data.y));"
                      "return out[0];")


def slider_tap(browser, fraction: float) -> int:
    """Click the slider's track at ``fraction`` of its width (a real mouse click); returns the value."""
    x, y, w, h = browser.js(
        f"const v = Bokeh.index.find_one({model_js('state-slider')});"
        "const t = v.shadow_el.querySelector('.noUi-target') || v.el;"
        "const r = t.getBoundingClientRect(); return [r.left, r.top, r.width, r.height];")
    browser.click(x + fraction * w, y + h / 2)
    time.sleep(0.4)
    return browser.js(f"return {model_js('state-slider')}.value")


def legend_visible(browser) -> dict:
    """Legend label -> visible, over every legend of the page."""
    return browser.js("const out = {}; for (const m of Bokeh.documents[0].all_models)"
                      " if (m.type === 'LegendItem' && m.label) { const l = m.label.value ?? m.label;"
                      " out[l] = (out[l] || false) || m.visible; } return out;")


@pytest.mark.parametrize("example", ["hollow_page", "solid_page"])
def test_the_plan_page_loads_offline_and_the_slider_moves_the_state(browser, example, request):
    plan, page = request.getfixturevalue(example)
    assert plan.feasible
    text = page.read_text(encoding="utf-8")
    assert "<script src=" not in text and "<link" not in text  # nothing loaded from elsewhere
    open_clean(browser, page)
    main = "object-figure"
    before_y = outline_of_state(browser)
    before_px = pixels(browser, rect_of(browser, main))
    value = slider_tap(browser, 0.8)
    n = len(plan.replay.states) if plan.kind == "hollow" else len(plan.states)
    assert abs(value - 0.8 * (n - 1)) <= 0.1 * n  # the click put the handle near 80 % of the states
    after_y = outline_of_state(browser)
    if plan.kind == "hollow":
        expected = plan.replay.states[value].shape
        drawn_y = np.asarray(after_y)[:-1] / 1e3
        assert np.allclose(drawn_y, expected[:, 1], atol=1e-9 * plan.space.size)
    assert not np.allclose(before_y, after_y)
    after_px = pixels(browser, rect_of(browser, main))
    assert np.abs(after_px - before_px).max() > 50  # the drawing changed, not just the data
    assert "state %d of %d" % (value + 1, n) in browser.js(f"return {model_js('state-info')}.text")
    assert [e for e in browser.console() if e["level"] == "SEVERE"] == []


def test_the_legend_names_only_what_is_drawn(browser, hollow_page):
    plan, page = hollow_page
    open_clean(browser, page)
    shown = legend_visible(browser)
    # at rest the fingers push nothing: no finger-force entry; later they push: it is there
    assert shown["finger force"] is False and shown["support force"] is True
    browser.js(f"{model_js('state-slider')}.value = {len(plan.replay.states) // 2}")
    time.sleep(0.2)
    assert legend_visible(browser)["finger force"] is True


def test_the_play_button_advances_the_state(browser, hollow_page):
    _, page = hollow_page
    open_clean(browser, page)
    x, y, w, h = rect_of(browser, "play-button")
    browser.click(x + w / 2, y + h / 2)
    time.sleep(1.0)
    assert browser.js(f"return {model_js('state-slider')}.value") > 2
    browser.click(x + w / 2, y + h / 2)  # pause
    time.sleep(0.3)
    v = browser.js(f"return {model_js('state-slider')}.value")
    time.sleep(0.5)
    assert browser.js(f"return {model_js('state-slider')}.value") == v


def test_the_solid_page_draws_slipping_patches(browser, solid_page):
    plan, page = solid_page
    open_clean(browser, page)
    slipping = [k for k, r in enumerate(plan.states) if len(r.state.slipping)]
    assert slipping, "the area example slips somewhere"
    browser.js(f"{model_js('state-slider')}.value = {slipping[-1]}")
    time.sleep(0.3)
    n_slip = browser.js("for (const m of Bokeh.documents[0].all_models) if (m.name === 'slipping')"
                        " return m.data.x.length; return -1")
    assert n_slip == len(plan.states[slipping[-1]].state.slipping) + int(np.sum(
        plan.states[slipping[-1]].state.seg_mode == 3))
    assert legend_visible(browser)["slipping"] is True


@pytest.mark.parametrize("outcome", ["proven unreachable", "planning and straight squeeze"])
def test_a_click_on_the_sweep_map_shows_the_placement(browser, sweep_page, outcome):
    open_clean(browser, sweep_page)
    k, x, y, a, b = browser.js(
        f"const cells = {model_js('placement-cells')}; const v = Bokeh.index.find_one({model_js('placement-map')});"
        "const k = cells.data.outcome.findIndex(o => o.startsWith(arguments[0]));"
        "if (k < 0) return [k, 0, 0, 0, 0];"
        "const r = v.canvas_view.el.getBoundingClientRect();"
        "return [k, r.left + v.frame.x_scale.compute(cells.data.i[k]),"
        " r.top + v.frame.y_scale.compute(cells.data.j[k]), cells.data.n1[k], cells.data.n2[k]];", outcome)
    assert k >= 0, f"the small sweep has a placement '{outcome}'"
    browser.click(x, y)
    time.sleep(0.4)
    detail = browser.js(f"return {model_js('placement-detail')}.text")
    assert f"placement ({min(a, b)}, {max(a, b)})" in detail
    assert outcome in detail
    assert ("certificate" in detail) if outcome.startswith("proven") else ("trials" in detail)
    chosen = browser.js(f"const d = {model_js('chosen-fingers')}.data; return [Array.from(d.x), Array.from(d.y)]")
    sc = fl.load_scenario(Path(sweep_page).parents[1] / "small.toml")
    expected = sc.finger_outline[[min(a, b), max(a, b)]] * 1e3
    assert np.allclose(np.sort(chosen[0]), np.sort(expected[:, 0]))
    assert [e for e in browser.console() if e["level"] == "SEVERE"] == []

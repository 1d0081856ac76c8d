"""What every viewer page shares: Bokeh figures in millimetres, the state player, arrows, cones,
tables, and writing one self-contained HTML file.

A page is built from Bokeh models and written by :func:`save_page` with Bokeh's INLINE
resources: the library's JavaScript (BSD-3-Clause, its licence kept in the file's script
header) is copied into the file, so the page opens offline, from disk, with no server and no
network fetch. Nothing here computes mechanics; lengths are drawn in millimetres, forces in
newtons.

A *layer* is one glyph's data at every replayed state: a
:class:`~bokeh.models.ColumnDataSource` and one data dictionary per state. :func:`player`
makes the slider and play button that swap every layer's data to the chosen state, move the
cursors of the plots along the path and hide the legend entry of a layer that draws nothing in
that state (no ghost entries).
"""

from __future__ import annotations

import html
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..common import MM

#: Colours shared by the pages (the PNG figures' palette).
COLORS = {"reference": "#a6a6a6", "shape": "#1f77b4", "mesh": "#d0d0d0", "force": "#d62728",
          "support": "#2ca02c", "cone": "#ff7f0e", "path": "#d62728", "rrt": "#8c8c8c",
          "straight": "#9467bd", "goal": "#ffbf00", "finger1": "#1f77b4", "finger2": "#2ca02c",
          "stick": "#2ca02c", "slip": "#d62728", "table": "#1f77b4", "fingertip": "#595959",
          "aggregate": "#000000", "table_fill": "#e0e0e0"}

CSS = """
 body { font-family: system-ui, -apple-system, "Segoe UI", Roboto, sans-serif; margin: 18px; color: #222; }
 .fl-head h1 { font-size: 20px; margin: 0 0 4px 0; }
 .fl-head p { margin: 2px 0; font-size: 13px; }
 table.fl { border-collapse: collapse; font-size: 12.5px; }
 table.fl td, table.fl th { border-bottom: 1px solid #e3e3e3; padding: 2px 8px; text-align: left; vertical-align: top; }
 table.fl th { background: #f4f4f4; }
 .fl-ok { color: #1a7f37; font-weight: 600; }
 .fl-bad { color: #b42318; font-weight: 600; }
 .fl-note { color: #555; font-size: 12px; }
 .fl-state { font-family: ui-monospace, Menlo, Consolas, monospace; font-size: 12.5px; }
"""


def bokeh():
    """The Bokeh modules the pages use (imported on first use: planning never loads them)."""
    import bokeh.layouts as layouts
    import bokeh.models as models
    import bokeh.plotting as plotting

    return plotting, models, layouts


def mm(xy) -> np.ndarray:
    """Metres to millimetres, as float64 (for the page's data)."""
    return np.asarray(xy, float) * MM


def closed_mm(xy) -> np.ndarray:
    """A closed outline (k + 1, 2) in mm from k points in metres."""
    xy = np.asarray(xy, float)
    return np.vstack([xy, xy[:1]]) * MM


def plane_figure(title: str, width: int = 620, height: int = 520, **kw):
    """A figure of the plane: x and y in mm, equal scales, pan and wheel zoom."""
    plotting, models, _ = bokeh()
    fig = plotting.figure(title=title, width=width, height=height, match_aspect=True, aspect_scale=1.0,
                          tools="pan,wheel_zoom,box_zoom,reset,save", active_scroll="wheel_zoom", **kw)
    fig.xaxis.axis_label = "x (mm)"
    fig.yaxis.axis_label = "y (mm)"
    fig.grid.grid_line_alpha = 0.35
    return fig


def fix_view(fig, lo, hi) -> None:
    """Keep the box ``lo``-``hi`` (mm), which holds every state, in ``fig``'s view (an invisible
    glyph at its corners; see :func:`static_ranges`)."""
    fig.scatter([lo[0], hi[0]], [lo[1], hi[1]], alpha=0, size=1)


def static_ranges(fig, layers: "Layers") -> None:
    """Fit ``fig``'s ranges once, to the glyphs that do not change with the state: the view
    stays put while the player swaps the data, and nothing is refitted at every state."""
    _, models, _ = bokeh()
    static = [r for r in fig.renderers if getattr(r, "data_source", None) not in layers.sources]
    if len(static) == len(fig.renderers):
        return  # nothing changes with the state here
    for rng in (fig.x_range, fig.y_range):
        if isinstance(rng, models.DataRange1d):
            rng.renderers = static


def line_figure(title: str, x_label: str, y_label: str, width: int = 620, height: int = 250, **kw):
    """A figure of quantities along the path, with axis labels that carry their units."""
    plotting, _, _ = bokeh()
    fig = plotting.figure(title=title, width=width, height=height, tools="pan,wheel_zoom,box_zoom,reset,save",
                          **kw)
    fig.xaxis.axis_label = x_label
    fig.yaxis.axis_label = y_label
    fig.grid.grid_line_alpha = 0.35
    return fig


def table_strip(fig, x0: float, x1: float, depth: float) -> None:
    """The table: a grey strip of ``depth`` mm below y = 0 from x0 to x1 (mm), and its surface line."""
    fig.quad(left=[x0], right=[x1], bottom=[-depth], top=[0.0], fill_color=COLORS["table_fill"], line_alpha=0,
             level="underlay")
    fig.segment(x0=[x0], y0=[0.0], x1=[x1], y1=[0.0], line_color="black", line_width=1.2)


def cone_patches(points, normals, slope: float, length: float) -> dict:
    """Friction cones as a patches data dictionary (mm).

    Parameters
    ----------
    points, normals : (k, 2) arrays
        Apexes (m) and inward normals (any length; a zero normal draws nothing).
    slope : float
        tan of the half-angle (kappa mu for the narrowed cone, mu for the full one).
    length : float
        Length of the cone along its normal (m).
    """
    xs, ys = [], []
    ang = np.arctan(slope)
    for p, n in zip(np.atleast_2d(points), np.atleast_2d(normals)):
        nn = np.linalg.norm(n)
        if not np.isfinite(nn) or nn == 0:
            continue
        n = n / nn
        tri = [p]
        for a in (ang, -ang):
            r = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
            tri.append(p + length * (r @ n) / np.cos(ang))
        tri = np.array(tri) * MM
        xs.append(tri[:, 0])
        ys.append(tri[:, 1])
    return {"xs": xs, "ys": ys}


def arrows(points, vectors, scale: float, floor: float = 0.0, **extra) -> dict:
    """Arrows from ``points`` (m) along ``vectors`` (N) drawn at ``scale`` (m/N), as a segment data
    dictionary in mm; vectors not longer than ``floor`` (N) are left out. ``extra`` columns (one
    value per arrow, before the floor) are kept for the hover."""
    p = np.atleast_2d(np.asarray(points, float)).reshape(-1, 2)
    v = np.atleast_2d(np.asarray(vectors, float)).reshape(-1, 2)
    keep = np.linalg.norm(v, axis=1) > floor
    q = p + v * scale
    data = {"x0": p[keep, 0] * MM, "y0": p[keep, 1] * MM, "x1": q[keep, 0] * MM, "y1": q[keep, 1] * MM,
            "fx": v[keep, 0], "fy": v[keep, 1], "f": np.linalg.norm(v[keep], axis=1)}
    for k, col in extra.items():
        data[k] = [c for c, kk in zip(col, keep) if kk]
    return data


def points(xy, **extra) -> dict:
    """A scatter data dictionary (mm) of points in metres, with optional extra columns."""
    xy = np.asarray(xy, float).reshape(-1, 2) * MM
    return {"x": xy[:, 0], "y": xy[:, 1], **extra}


@dataclass
class Layers:
    """Glyph sources whose data change with the state, and what the player needs of them.

    Attributes
    ----------
    sources, frames : lists
        One ColumnDataSource and its list of per-state data dictionaries per layer.
    items : list
        Per layer, the legend items it owns (hidden in states where it draws nothing).
    """

    sources: list = field(default_factory=list)
    frames: list = field(default_factory=list)
    owners: list = field(default_factory=list)

    def add(self, frames: list, name: str | None = None) -> object:
        """A new source showing ``frames[0]`` (named ``name``, for the tests); returns it (draw
        glyphs on it)."""
        _, models, _ = bokeh()
        src = models.ColumnDataSource(data=dict(frames[0]), name=name)
        self.sources.append(src)
        self.frames.append(list(frames))
        self.owners.append(None)
        return src

    def own(self, src, renderer) -> None:
        """The legend entry of ``renderer`` belongs to ``src``'s layer (see :func:`hide_empty`)."""
        k = self.sources.index(src)
        self.owners[k] = renderer

    def ever_drawn(self, src) -> bool:
        k = self.sources.index(src)
        return any(len(next(iter(f.values()), ())) for f in self.frames[k])


def legend_outside(fig, location: str = "right") -> None:
    """Put a figure's legend beside it (clicking an entry hides its layer)."""
    if not fig.legend:
        return
    leg = fig.legend[0]
    leg.click_policy = "hide"
    leg.label_text_font_size = "9pt"
    leg.spacing = 0
    leg.padding = 4
    fig.add_layout(leg, location)


def drop_unused_legend_items(fig, layers: Layers) -> None:
    """Remove the legend entries of layers that draw nothing in any state (no ghost entries)."""
    if not fig.legend:
        return
    for leg in fig.legend:
        keep = []
        for item in leg.items:
            srcs = [r.data_source for r in item.renderers if hasattr(r, "data_source")]
            static = [s for s in srcs if s not in layers.sources]
            dynamic = [s for s in srcs if s in layers.sources]
            if static and all(len(next(iter(s.data.values()), ())) == 0 for s in static) and not dynamic:
                continue
            if dynamic and not any(layers.ever_drawn(s) for s in dynamic):
                continue
            keep.append(item)
        leg.items = keep


def legend_map(figs, layers: Layers) -> list:
    """Per layer, the legend items (in any of ``figs``) showing one of its glyphs."""
    out = [[] for _ in layers.sources]
    for fig in figs:
        for leg in fig.legend:
            for item in leg.items:
                for r in item.renderers:
                    src = getattr(r, "data_source", None)
                    if src in layers.sources:
                        out[layers.sources.index(src)].append(item)
    return out


PLAYER_JS = """
const i = Math.round(slider.value);
for (let k = 0; k < sources.length; k++) {
  let d = frames[k][i];
  if (d instanceof Map) d = Object.fromEntries(d);
  sources[k].data = d;
  const cols = Object.values(d);
  const n = cols.length ? cols[0].length : 0;
  for (const item of items[k]) if (item.visible !== (n > 0)) item.visible = n > 0;  // a change re-lays the legend
}
for (const c of cursors) c.location = positions[i];
const M = (mesh instanceof Map) ? Object.fromEntries(mesh) : mesh;
if (M !== null) {  // mesh edges from the state's node positions (mm), NaN between edges
  const P = M.frames, E = M.edges, off = i * M.stride, m = E.length / 2;
  const x = new Float64Array(3 * m), y = new Float64Array(3 * m);
  for (let e = 0; e < m; e++) {
    const a = off + 2 * E[2 * e], b = off + 2 * E[2 * e + 1];
    x[3 * e] = P[a]; y[3 * e] = P[a + 1]; x[3 * e + 1] = P[b]; y[3 * e + 1] = P[b + 1];
    x[3 * e + 2] = NaN; y[3 * e + 2] = NaN;
  }
  M.source.data = {x: x, y: y};
}
info.text = texts[i];
"""

PLAY_JS = """
if (window._fl_timer) {
  clearInterval(window._fl_timer); window._fl_timer = null; button.label = "\u25b6 play"; return;
}
button.label = "\u23f8 pause";
if (slider.value >= slider.end) slider.value = slider.start;
window._fl_timer = setInterval(() => {
  if (slider.value >= slider.end) { clearInterval(window._fl_timer); window._fl_timer = null;
                                    button.label = "\u25b6 play"; return; }
  slider.value = slider.value + 1;
}, interval);
"""


def mesh_lines(edges, nodes_mm) -> dict:
    """Line data (mm) of mesh ``edges`` (m, 2) over node positions (n, 2) in mm, NaN between edges."""
    e = np.asarray(edges, int)
    x = np.full(3 * len(e), np.nan)
    y = np.full(3 * len(e), np.nan)
    x[0::3], x[1::3] = nodes_mm[e[:, 0], 0], nodes_mm[e[:, 1], 0]
    y[0::3], y[1::3] = nodes_mm[e[:, 0], 1], nodes_mm[e[:, 1], 1]
    return {"x": x, "y": y}


def player(layers: Layers, figs, cursors, positions, texts, interval_ms: int = 120, mesh=None):
    """The state slider, its play button and the state's description, wired to every layer.

    Parameters
    ----------
    layers : Layers
    figs : list of figures
        Their legends' entries of layers that draw nothing at a state are hidden at that state.
    cursors : list of Span
        Moved to ``positions[i]`` at state i (the plots along the path).
    positions : sequence of float
        The cursor position of every state (the plots' abscissa, mm).
    texts : list of str
        HTML describing every state.
    mesh : (ColumnDataSource, (m, 2) int array, (states, n, 2) array), optional
        A line source drawing mesh edges, the edges, and every state's node positions (mm):
        the page rebuilds the edges' lines from the positions (far smaller than the lines).

    Returns
    -------
    (Slider, Button, Div)
    """
    _, models, _ = bokeh()
    n = len(texts)
    slider = models.Slider(start=0, end=max(n - 1, 1), value=0, step=1, title="replayed state",
                           width=520, name="state-slider", disabled=n < 2)
    info = div(texts[0], width=900, height=40, name="state-info")  # a fixed size: no re-layout per state
    items = legend_map(figs, layers)
    cb = models.CustomJS(args=dict(slider=slider, sources=layers.sources, frames=layers.frames, items=items,
                                   cursors=list(cursors), positions=[float(p) for p in positions], texts=texts,
                                   info=info, mesh=None if mesh is None else dict(
                                       source=mesh[0], edges=np.asarray(mesh[1], np.int32).ravel(),
                                       frames=np.asarray(mesh[2], np.float32).ravel(),
                                       stride=int(np.asarray(mesh[2])[0].size))), code=PLAYER_JS)
    slider.js_on_change("value", cb)
    button = models.Button(label="\u25b6 play", width=90, name="play-button", button_type="primary")
    button.js_on_event("button_click", models.CustomJS(args=dict(slider=slider, button=button,
                                                                 interval=int(interval_ms)), code=PLAY_JS))
    for fig in figs:
        static_ranges(fig, layers)
    for k, src in enumerate(layers.sources):  # the first state's legend, as the callback would set it
        d = layers.frames[k][0]
        for item in items[k]:
            item.visible = len(next(iter(d.values()), ())) > 0
    return slider, button, info


def cursor(fig):
    """A vertical cursor line on ``fig`` (moved by the player)."""
    _, models, _ = bokeh()
    span = models.Span(location=0.0, dimension="height", line_color="black", line_dash="dotted", line_width=1.5)
    fig.add_layout(span)
    return span


def draw_arrows(fig, src, color: str, label: str | None, width: float = 2.0, head: int = 9, hover=None):
    """Arrows of a segment source: the shaft (a legend entry, hover) and a head at its end."""
    _, models, _ = bokeh()
    kw = {"legend_label": label} if label else {}
    r = fig.segment("x0", "y0", "x1", "y1", source=src, line_color=color, line_width=width, **kw)
    fig.add_layout(models.Arrow(source=src, x_start="x0", y_start="y0", x_end="x1", y_end="y1", line_alpha=0,
                                end=models.NormalHead(size=head, fill_color=color, line_color=color)))
    if hover:
        fig.add_tools(models.HoverTool(renderers=[r], tooltips=hover))
    return r


FORCE_HOVER = [("force", "@f{0.0000} N"), ("fx, fy", "@fx{0.0000}, @fy{0.0000} N")]


def fmt(value, unit: str = "", digits: int = 4) -> str:
    """A value for a table cell: numbers to ``digits`` significant digits with their unit."""
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, (int, np.integer)):
        return f"{int(value)}{' ' + unit if unit else ''}"
    if isinstance(value, (float, np.floating)):
        return f"{float(value):.{digits}g}{' ' + unit if unit else ''}"
    if isinstance(value, (list, tuple)):
        if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value):
            return "(" + ", ".join(f"{float(v):.{digits}g}" for v in value) + ")" + (f" {unit}" if unit else "")
        return html.escape(str(value))
    return html.escape(str(value))


def div(text: str, **kw):
    """A Bokeh Div of HTML ``text`` styled by :data:`CSS` (Bokeh draws it in a shadow root of its own)."""
    _, models, _ = bokeh()
    return models.Div(text=text, stylesheets=[CSS], **kw)


def html_table(rows, head=("quantity", "value")) -> str:
    """An HTML table from (name, value-html) rows."""
    body = "".join(f"<tr><td>{html.escape(str(k))}</td><td>{v}</td></tr>" for k, v in rows)
    return f"<table class='fl'><tr><th>{head[0]}</th><th>{head[1]}</th></tr>{body}</table>"


#: Units of the trust report's keys (plan.json's ``nonlinear`` block), in the units drawn.
TRUST_UNITS = {"table_force_at_goal": ("N", 1.0), "extra_lift": ("mm", MM), "sag": ("mm", MM),
               "min_cone_margin_deg": ("deg", 1.0), "min_true_cone_margin_deg": ("deg", 1.0),
               "true_lift_off": ("mm", MM)}
TRUST_NAMES = {"model": "planned with mechanics", "ok": "exact model confirms the plan",
               "lifts_at_goal": "lifts at the goal (exact)", "table_force_at_goal": "table force at the goal (exact)",
               "extra_lift": "further lift until lift-off (exact)",
               "min_cone_margin_deg": "least margin to the narrowed cones (exact)",
               "min_true_cone_margin_deg": "least margin to the mu cones (exact)",
               "sag": "largest displacement at rest (exact)", "sag_ratio": "sag over the object's size",
               "rest_stable": "exact rest state stable", "rest_stability": "rest stability (eigenvalue ratio)",
               "self_intersecting": "an exact outline crosses itself", "true_lift_off": "exact lift-off state",
               "states": "exact states computed", "error": "why the exact replay stopped",
               "modes_consistent": "contact modes consistent with the linear replay",
               "first_inconsistent_state": "first inconsistent state", "inconsistency": "what is violated",
               "mechanics": "exact model", "states_with_segment_contacts": "states with segment contacts",
               "warning": "warning"}


def trust_html(block: dict | None, linear: list) -> str:
    """The trust report: the plan's own (linear) checks beside plan.json's ``nonlinear`` block.

    ``linear`` is a list of (name, value-html) rows of the linear model's own figures (e.g. the
    replay's least cone margin), shown first for comparison.
    """
    if block is None:
        return "<h3>Trust report</h3><p class='fl-note'>no exact check: the plan has no rest state</p>"
    ok = block.get("ok")
    verdict = ("<span class='fl-ok'>the exact (geometrically nonlinear) model confirms the plan</span>" if ok else
               "<span class='fl-bad'>the exact (geometrically nonlinear) model does not confirm the plan</span>")
    warn = block.get("warning")
    rows = [(f"linear: {k}", v) for k, v in linear]
    for key, value in block.items():
        if key in ("warning", "ok"):
            continue
        unit, factor = TRUST_UNITS.get(key, ("", 1.0))
        if isinstance(value, (int, float)) and not isinstance(value, bool) and factor != 1.0:
            value = value * factor
        elif isinstance(value, list) and factor != 1.0:
            value = [v * factor for v in value]
        rows.append((f"exact: {TRUST_NAMES.get(key, key)}", fmt(value, unit)))
    return (f"<h3>Trust report: linear model against exact mechanics</h3><p>{verdict}</p>"
            + (f"<p class='fl-bad'>{html.escape(warn)}</p>" if warn else "") + html_table(rows, ("check", "value")))


def save_page(layout, path: Path, title: str) -> Path:
    """Write ``layout`` as one self-contained HTML file (Bokeh's JavaScript inlined) to ``path``."""
    from bokeh.embed import file_html
    from bokeh.resources import INLINE

    text = file_html(layout, INLINE, title=title)
    end = text.index("</title>") + len("</title>")  # before the inlined scripts (they hold "</head>" too)
    text = text[:end] + "\n<style>" + CSS + "</style>" + text[end:]
    path = Path(path)
    path.write_text(text, encoding="utf-8")
    return path

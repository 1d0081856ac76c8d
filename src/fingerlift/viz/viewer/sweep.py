"""The viewer page of a sweep report: the map of placements, coloured by verdict.

Every placement (finger node i, finger node j) is a cell of a finger x finger matrix coloured
by its outcome (the classes of ``placements.png``); hovering a cell tells its outcome, trials
and verdict, and a click on it shows the placement's summary beside the map: its plan (work,
goal, segments, planner iterations, cone margin, per trial) or its certificate (verdict and
what was proven), or why it was excluded, and marks its two finger nodes on the outline. The
report hands the page plain values (:class:`SweepPage`); nothing here reads the store.
"""

from __future__ import annotations

import html
from dataclasses import dataclass, field

import numpy as np

from ..common import MM
from . import page


@dataclass
class Placement:
    """One placement of the map.

    Attributes
    ----------
    finger1, finger2 : int
        Its finger nodes.
    outcome : str
        Its outcome class (a legend label).
    color : str
        The class's colour.
    hover : str
        One line for the hover.
    rows : list of (str, str)
        Its summary (name, plain-text value), shown on a click.
    trials : list of dict
        Its trials (plain-text values), shown as a table on a click.
    """

    finger1: int
    finger2: int
    outcome: str
    color: str
    hover: str
    rows: list = field(default_factory=list)
    trials: list = field(default_factory=list)


@dataclass
class SweepPage:
    """What the sweep page draws, in SI units (the page draws millimetres).

    Attributes
    ----------
    name : str
        The scenario's name.
    nodes : list of int
        Candidate finger nodes (the map's axes).
    outline : (n, 2) array
        The outline the fingers touch (m).
    supports : list of int or None
        Nodes resting on the table.
    node_share : (m,) array
        Per candidate node, the share of its placements graspable by planning.
    placements : list of Placement
    summary : list of (str, str)
        The report's summary table.
    """

    name: str
    nodes: list
    outline: np.ndarray
    supports: list | None
    node_share: np.ndarray
    placements: list
    summary: list


TAP_JS = """
const k = cells.selected.indices[0];
if (k === undefined) return;
const p = cells.data.p[k];
detail.text = texts[p];
for (const item of items) item.visible = true;
chosen.data = {x: [xy[4 * p], xy[4 * p + 2]], y: [xy[4 * p + 1], xy[4 * p + 3]], finger: ["finger 1", "finger 2"]};
"""


def _detail(sp: SweepPage, p: Placement) -> str:
    head = (f"<h3>placement ({p.finger1}, {p.finger2})</h3><p><span style='display:inline-block;width:12px;"
            f"height:12px;background:{p.color};border:1px solid #444'></span> {html.escape(p.outcome)}</p>")
    text = head + page.html_table([(k, html.escape(v)) for k, v in p.rows])
    if p.trials:
        cols = list(p.trials[0])
        text += ("<h4>trials</h4><table class='fl'><tr>" + "".join(f"<th>{html.escape(c)}</th>" for c in cols)
                 + "</tr>" + "".join("<tr>" + "".join(f"<td>{html.escape(str(t[c]))}</td>" for c in cols) + "</tr>"
                                     for t in p.trials) + "</table>")
    return text


def build(sp: SweepPage):
    """The page's Bokeh layout."""
    plotting, models, layouts = page.bokeh()
    index = {int(n): k for k, n in enumerate(sp.nodes)}
    outline = np.asarray(sp.outline, float)
    cols = {"i": [], "j": [], "n1": [], "n2": [], "outcome": [], "color": [], "hover": [], "p": []}
    for k, p in enumerate(sp.placements):
        for a, b in ((p.finger1, p.finger2), (p.finger2, p.finger1)):
            cols["i"].append(index[a])
            cols["j"].append(index[b])
            cols["n1"].append(a)
            cols["n2"].append(b)
            cols["outcome"].append(p.outcome)
            cols["color"].append(p.color)
            cols["hover"].append(p.hover)
            cols["p"].append(k)
    cells = models.ColumnDataSource(cols, name="placement-cells")
    m = len(sp.nodes)
    step = max(1, int(np.ceil(m / 10)))
    fig = plotting.figure(title=f"{sp.name}: outcome of every placement (click a cell)", width=620, height=620,
                          x_range=(-0.5, m - 0.5), y_range=(-0.5, m - 0.5), tools="tap,pan,wheel_zoom,reset,save",
                          match_aspect=True, name="placement-map")
    r = fig.rect("i", "j", 1, 1, source=cells, fill_color="color", line_color="white", line_width=0.3,
                 legend_group="outcome", selection_line_color="black", selection_line_width=2.5,
                 nonselection_fill_alpha=0.75)
    fig.add_tools(models.HoverTool(renderers=[r], tooltips=[("fingers", "@n1, @n2"), ("", "@hover")]))
    ticks = list(range(0, m, step))
    for axis in (fig.xaxis, fig.yaxis):
        axis.ticker = models.FixedTicker(ticks=ticks)
        axis.major_label_overrides = {t: str(int(sp.nodes[t])) for t in ticks}
    fig.xaxis.axis_label = "finger node i (outline node number)"
    fig.yaxis.axis_label = "finger node j (outline node number)"
    fig.grid.visible = False
    fig.legend[0].location = "top_left"
    page.legend_outside(fig, "below")
    fig.legend[0].click_policy = "none"
    shape = page.plane_figure("the outline and its candidate finger nodes",
                              width=560, height=460)
    c = page.closed_mm(outline)
    shape.line(c[:, 0], c[:, 1], line_color="#999999", legend_label="outline")
    shape.segment(x0=[c[:, 0].min() - 10], y0=[0], x1=[c[:, 0].max() + 10], y1=[0], line_color="black",
                  legend_label="table")
    from bokeh.transform import linear_cmap

    share = np.asarray(sp.node_share, float)
    pts = outline[list(sp.nodes)] * MM
    src = models.ColumnDataSource({"x": pts[:, 0], "y": pts[:, 1], "share": share, "node": list(sp.nodes)})
    cmap = linear_cmap("share", "Viridis256", 0, 1)
    g = shape.scatter("x", "y", source=src, size=9, fill_color=cmap, line_color="black", line_width=0.4)
    shape.add_tools(models.HoverTool(renderers=[g], tooltips=[("node", "@node"), ("graspable share", "@share{0.00}")]))
    bar = models.ColorBar(color_mapper=cmap["transform"], title="share of the node's placements graspable (1)",
                          width=10)
    shape.add_layout(bar, "right")
    if sp.supports:
        s = outline[list(sp.supports)] * MM
        shape.scatter(s[:, 0], s[:, 1], marker="triangle", size=12, color="#2ca02c", legend_label="table supports")
    xy = np.array([[*outline[p.finger1], *outline[p.finger2]] for p in sp.placements]).ravel() * MM
    chosen = models.ColumnDataSource({"x": [], "y": [], "finger": []}, name="chosen-fingers")
    shape.scatter("x", "y", source=chosen, marker="circle_x", size=18, fill_alpha=0, line_color="#d62728",
                  line_width=2.5, legend_label="the clicked placement's fingers")
    page.legend_outside(shape, "below")
    shape.legend[0].ncols = 2
    items = [it for it in shape.legend[0].items if any(getattr(r, "data_source", None) is chosen for r in it.renderers)]
    for it in items:  # no entry until a placement is clicked
        it.visible = False
    texts = [_detail(sp, p) for p in sp.placements]
    detail = page.div("<h3>click a placement on the map</h3><p class='fl-note'>its plan summary, its certificate "
                      "or why it was excluded appears here</p>", width=600, name="placement-detail")
    cells.selected.js_on_change("indices", models.CustomJS(args=dict(cells=cells, texts=texts, detail=detail, items=items,
                                                                     chosen=chosen, xy=xy.astype(float)),
                                                           code=TAP_JS))
    head = page.div(f"<div class='fl-head'><h1>sweep of {html.escape(sp.name)}</h1><p>hover a cell for its outcome; "
                    "click it for its plan or certificate summary; scroll to zoom.</p></div>"
                    + page.html_table([(k, html.escape(str(v))) for k, v in sp.summary]), width=1200)
    return layouts.column(head, layouts.row(fig, layouts.column(shape, detail)))

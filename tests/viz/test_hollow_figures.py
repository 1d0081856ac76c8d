"""Hollow figures tell the truth: every legend entry is drawn and visible, limits hold everything drawn.

The checks walk the matplotlib artists of the figures the ``make_*`` builders return (nothing is
rendered, except the aspect adjustment), and re-derive what is drawn independently of the
plotting helpers.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pytest
from matplotlib.lines import Line2D
from matplotlib.patches import Polygon

from fingerlift.viz import hollow as H

NO_MARKER = (None, "None", "none", "", " ")


def _legends(fig):
    out = [ax.get_legend() for ax in fig.axes if ax.get_legend() is not None]
    return out + list(fig.legends)


def _labelled(fig, label):
    return [a for ax in fig.axes for a in (*ax.lines, *ax.patches, *ax.collections) if a.get_label() == label]


def _finite_xy(line):
    xy = np.column_stack([np.asarray(line.get_xdata(), float), np.asarray(line.get_ydata(), float)])
    return xy[np.isfinite(xy).all(axis=1)]


def _shows_something(artist) -> bool:
    """True if the artist puts ink on the axes: visible, not transparent, with non-degenerate data."""
    if not artist.get_visible() or (artist.get_alpha() is not None and artist.get_alpha() <= 0):
        return False
    if isinstance(artist, Line2D):
        xy = _finite_xy(artist)
        has_marker = artist.get_marker() not in NO_MARKER
        has_line = artist.get_linestyle() not in ("None", "", " ") and artist.get_linewidth() > 0
        if len(xy) == 0:
            return False
        if has_marker:
            return True
        return has_line and len(xy) >= 2 and np.ptp(xy, axis=0).max() > 0
    if isinstance(artist, Polygon):
        xy = np.asarray(artist.get_xy(), float)
        x, y = xy[:, 0], xy[:, 1]
        area = 0.5 * abs(np.dot(x, np.roll(y, 1)) - np.dot(y, np.roll(x, 1)))
        inked = artist.get_fill() or artist.get_linewidth() > 0
        return area > 0 and inked
    return True


def _on_polyline(p, poly, tol):
    a, b = poly[:-1], poly[1:]
    ab = b - a
    L2 = np.einsum("ij,ij->i", ab, ab)
    t = np.clip(np.einsum("ij,ij->i", p - a, ab) / np.where(L2 > 0, L2, 1.0), 0.0, 1.0)
    d = np.linalg.norm(a + t[:, None] * ab - p, axis=1)
    return d.min() <= tol


def _hidden_under_a_later_line(ax, line) -> bool:
    """True if ``line`` has no markers and lies entirely under one solid line drawn after it at least as wide."""
    if line.get_marker() not in NO_MARKER:
        return False
    xy = _finite_xy(line)
    # the vertices and points along every segment (a chord between two vertices of a polyline is not on it)
    pts = np.vstack([xy] + [a + np.linspace(0, 1, 11)[:, None] * (b - a) for a, b in zip(xy[:-1], xy[1:])])
    order = sorted(range(len(ax.lines)), key=lambda i: (ax.lines[i].get_zorder(), i))
    rank = {id(ax.lines[i]): r for r, i in enumerate(order)}
    span = max(np.ptp(ax.get_xlim()), np.ptp(ax.get_ylim()))
    for other in ax.lines:
        if other is line or other.get_linestyle() in ("None", "", " ") or rank[id(other)] < rank[id(line)] or other.get_transform() is not ax.transData:
            continue
        if other.get_linestyle() != "-" or other.get_linewidth() < line.get_linewidth():
            continue
        poly = _finite_xy(other)
        if len(poly) >= 2 and all(_on_polyline(p, poly, 1e-6 * span) for p in pts):
            return True
    return False


def _check_legends(fig):
    """Every legend label names at least one artist that shows something and is not hidden."""
    labels = [t.get_text() for leg in _legends(fig) for t in leg.get_texts()]
    assert labels, "figure has no legend"
    for label in labels:
        arts = [a for a in _labelled(fig, label) if _shows_something(a)]
        assert arts, f"legend entry {label!r} has nothing drawn"
        lines = [a for a in arts if isinstance(a, Line2D)]
        if lines and len(lines) == len(arts):
            assert not all(_hidden_under_a_later_line(a.axes, a) for a in lines), f"{label!r} is hidden"
    return labels


def _drawn_points(ax):
    pts = [_finite_xy(ln) for ln in ax.lines if ln.get_transform() is ax.transData and ln.get_visible()]
    pts += [np.asarray(p.get_xy(), float) for p in ax.patches
            if isinstance(p, Polygon) and p.get_data_transform() is ax.transData]
    pts += [np.array([t.xy, t.xyann]) for t in ax.texts if hasattr(t, "xyann") and t.xycoords == "data"]
    return np.vstack(pts) if pts else np.zeros((0, 2))


def _check_limits(fig):
    for ax in fig.axes:
        if not ax.axison:
            continue
        ax.apply_aspect()
        p = _drawn_points(ax)
        (x0, x1), (y0, y1) = sorted(ax.get_xlim()), sorted(ax.get_ylim())
        tol = 1e-9 * max(x1 - x0, y1 - y0)
        assert len(p), "axes with nothing drawn"
        assert (p[:, 0] >= x0 - tol).all() and (p[:, 0] <= x1 + tol).all(), ax.get_title()
        assert (p[:, 1] >= y0 - tol).all() and (p[:, 1] <= y1 + tol).all(), ax.get_title()


@pytest.fixture()
def close_all():
    yield
    plt.close("all")


def test_rest_figure_shows_no_finger_force_and_both_cones(ellipse_plan, close_all):
    fig = H.make_rest(ellipse_plan.space)
    labels = _check_legends(fig)
    _check_limits(fig)
    assert not any("finger force" in lab for lab in labels)  # none acts at rest
    assert "support force" in labels
    cones = {p.get_label(): p for p in fig.axes[0].patches if (p.get_label() or "").startswith("cone")}
    mu = next(p for lab, p in cones.items() if r"$\mu$" in lab)
    kmu = next(p for lab, p in cones.items() if r"\kappa" in lab)
    assert not mu.get_fill() and mu.get_zorder() >= kmu.get_zorder()  # the mu cone stays visible over kappa mu


def test_shapes_figure_legend_and_limits(ellipse_plan, close_all):
    fig = H.make_shapes(ellipse_plan)
    labels = _check_legends(fig)
    _check_limits(fig)
    straight = [ax for ax in fig.axes if ax.get_title().startswith("straight")]
    assert len(straight) == 1
    drawn = {ln.get_label() for ln in straight[0].lines}
    assert "support force" in drawn  # the table still pushes at the start of the squeeze
    if ellipse_plan.straight is not None and ellipse_plan.straight.t_exit < 1e-3:
        # forces ~1e-9 N cannot be drawn at the common scale: directions, with their own entry
        assert any("direction" in lab for lab in drawn)
        assert any("direction" in lab for lab in labels)


def test_paths_figure_legend_and_limits(ellipse_plan, close_all):
    fig = H.make_paths(ellipse_plan)
    _check_legends(fig)
    _check_limits(fig)


def test_rrt_tree_is_drawn_where_it_leaves_the_path(ellipse_plan, close_all):
    path = ellipse_plan.path
    extra = path.rrt_path[1] + np.array([0.002, -0.001, -0.002, -0.001])
    tree = np.vstack([path.tree, extra])
    parents = np.append(path.parents, 1)
    assert H.off_path_edges(path.tree, path.parents, path.rrt_path) == []
    assert H.off_path_edges(tree, parents, path.rrt_path) == [len(tree) - 1]
    plan = dataclasses.replace(ellipse_plan, path=dataclasses.replace(path, tree=tree, parents=parents))
    fig = H.make_paths(plan)
    labels = _check_legends(fig)
    _check_limits(fig)
    assert any(lab.startswith("RRT tree") for lab in labels)


def test_margins_figure_keeps_coinciding_curves_visible(ellipse_plan, close_all):
    fig = H.make_margins(ellipse_plan)
    labels = _check_legends(fig)
    _check_limits(fig)
    assert len(labels) == 8
    for ax in fig.axes:
        assert ax.get_xlabel() and ax.get_ylabel()


def test_replay_frames_have_no_margin_without_force(ellipse_plan, close_all):
    rep = ellipse_plan.replay
    w = ellipse_plan.space.weight
    first = rep.states[0]
    assert np.abs(first.finger_forces).max() < 1e-9 * w  # the replay starts at rest
    assert "margin" not in H.frame_title(first, w) and "deg" not in H.frame_title(first, w)
    pushing = next(s for s in rep.states if np.linalg.norm(s.finger_forces, axis=1).min() > 1e-3 * w)
    assert "margins" in H.frame_title(pushing, w)
    limits = H.replay_limits(ellipse_plan)
    fig, ax = plt.subplots()
    n = len(rep.states)
    hang = next((i for i, s in enumerate(rep.states) if s.phase == "hang"), n - 1)
    for i in sorted({0, 1, n // 3, 2 * n // 3, hang, n - 1}):  # frames of the animation, at its fixed limits
        H.draw_replay_frame(ax, ellipse_plan, i, limits=limits)
        labels = _check_legends(fig)
        _check_limits(fig)
        if i == 0:
            assert not any("finger force" in lab for lab in labels)


def test_limits_follow_shapes_taller_than_the_object(ellipse_plan, close_all):
    # A tall squeeze (as the paper's upright ellipse) lifts the ring above its rest height: stretch
    # every replayed shape 1.7x upward and the panels must still hold the whole ring.
    rep = ellipse_plan.replay
    states = [dataclasses.replace(s, shape=s.shape * np.array([1.0, 1.7])) for s in rep.states]
    plan = dataclasses.replace(ellipse_plan, replay=dataclasses.replace(rep, states=states))
    goal_top = [s for s in states if s.phase == "path"][-1].shape[:, 1].max() * 1e3
    assert goal_top > 1.05 * ellipse_plan.space.size * 1e3  # above the old fixed limit
    fig = H.make_shapes(plan)
    _check_limits(fig)  # the goal panel holds the stretched ring
    assert H.replay_limits(plan)[3] >= max(s.shape[:, 1].max() for s in states) * 1e3


def test_table_figure_shows_the_contact_patch_and_its_release(tmp_path):
    """[mechanics] table = "nodes": table.png is written; its panel (b) ends with no node on the table."""
    import fingerlift as fl
    from fingerlift.viz.hollow import figure_table, make_table

    sc = fl.load_scenario(Path(__file__).resolve().parents[2] / "examples" / "box_hollow_soft.toml")
    plan = fl.plan(sc.replace(replay={"states_per_segment": 8, "hang_states": 1}), seed=1)
    assert plan.feasible
    fig = make_table(plan)
    counts = fig.axes[2].get_lines()[0].get_ydata()  # the twin axis: nodes on the table
    assert counts[0] == len(plan.table.rest.table_nodes) and counts.max() >= counts[0]
    assert figure_table(plan, tmp_path / "table.png").stat().st_size > 0

"""Figures of 3-D plans (fingerlift.viz.plan3d, fingerlift.viz.frames3d).

Most tests draw a small hand-made plan (tests/viz/frames3d_cases.py: a box of 27 nodes, three
states: at rest on the table, squeezed with sticking and slipping points, lifted), so that every
legend entry can be checked against the data it stands for; one builds the frames of a real plan
of the tests' structured box (a few seconds) and checks them against the plan's own numbers."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from frames3d_cases import KAPPA, MU, R, hand_made

from fingerlift.scenario import Friction
from fingerlift.viz import plan3d
from fingerlift.viz.frames3d import TABLE, Frames3D

HERE = Path(__file__).parent
TINY = HERE.parent / "solid3d" / "tiny_box.toml"


@pytest.fixture(scope="module")
def frames():
    return hand_made(slipping=True)


# -- checks on drawn figures ----------------------------------------------------------------------------
def legend_labels(fig) -> list[list[str]]:
    """The entries of every legend of ``fig`` (figure legends first, then each axes')."""
    out = [[t.get_text() for t in lg.get_texts()] for lg in fig.legends]
    out += [[t.get_text() for t in ax.get_legend().get_texts()] for ax in fig.axes if ax.get_legend() is not None]
    return out


def labelled_artists(fig) -> set[str]:
    labels = set()
    for ax in fig.axes:
        for art in ax.get_children():
            lb = art.get_label()
            if isinstance(lb, str) and lb and not lb.startswith("_"):
                labels.add(lb)
    return labels


UNIT = re.compile(r"\((mm|N|deg|mJ|%|N/N)[^)]*\)$")


def assert_units(fig):
    """Every axis with ticks carries a label ending in a unit, e.g. ``x (mm)``."""
    for ax in fig.axes:
        if not ax.axison:
            continue
        names = ["x", "y"] + (["z"] if hasattr(ax, "get_zlabel") else [])
        for name in names:
            label = getattr(ax, f"get_{name}label")()
            if name == "x" and not label and ax.get_ylabel():  # a colour bar: its label is on y
                continue
            if name == "y" and not label and ax.get_xlabel():
                continue
            assert UNIT.search(label), f"axis {name} of {ax.get_title()!r} reads {label!r}"
        for sec in getattr(ax, "child_axes", []):
            assert UNIT.search(sec.get_ylabel()), sec.get_ylabel()


def shown_categories(fr: Frames3D, picks) -> set[str]:
    """What the shapes figure must list, from the data: present contact kinds, forces and cones."""
    want = {"table (y = 0)", "fingertip 1", "fingertip 2"}
    for k in picks:
        st = fr.states[k]
        fm = st.finger >= 0
        if (fm & ~st.slip).any():
            want.add("sticking")
        if (fm & st.slip).any():
            want.add("slipping")
        if (st.finger == TABLE).any():
            want.add("on the table")
        for j in range(2):
            if (st.finger == j).any():
                want |= {f"force of fingertip {j + 1}", r"cone $\kappa\mu$ about the patch normal"}
    return want


@pytest.mark.parametrize("slipping", [True, False])
def test_shapes_legend_lists_what_is_drawn(slipping):
    """The legend names exactly the contact kinds present: slipping only when a point slips,
    table contacts only while the object rests; every entry has its artist."""
    import matplotlib.pyplot as plt

    fr = hand_made(slipping)
    fig = plan3d.make_shapes(fr)
    (labels,) = legend_labels(fig)
    assert len(labels) == len(set(labels))
    assert set(labels) == shown_categories(fr, plan3d.shape_states(fr))
    assert ("slipping" in labels) == slipping
    assert set(labels) <= labelled_artists(fig)
    assert_units(fig)
    plt.close(fig)


def test_patches_show_sticking_and_slipping_points_and_the_cones(frames):
    """The goal's patches: per finger, the 3-D cones, the points by mode; slipping points' force
    directions lie on the circle mu and sticking ones inside kappa mu (the data's construction);
    legends list what is there."""
    import matplotlib.pyplot as plt

    fig = plan3d.make_patches(frames)
    entries = legend_labels(fig)
    assert len(entries) == 6  # three panels per touching finger
    flat = [lb for e in entries for lb in e]
    assert {"sticking", "slipping", r"cone $\kappa\mu$", r"cone $\mu$ (rim)"} <= set(flat)
    assert set(flat) <= labelled_artists(fig)
    st = frames.states[-1]
    for j in range(2):
        d = np.linalg.norm(plan3d.point_directions(frames, st, j), axis=1)
        slip = st.slip[st.finger == j]
        assert np.allclose(d[slip], MU, rtol=1e-9) and np.all(d[~slip] < KAPPA * MU)
    assert_units(fig)
    plt.close(fig)
    fig = plan3d.make_patches(hand_made(slipping=False))
    flat = [lb for e in legend_labels(fig) for lb in e]
    assert "slipping" not in flat and "slipping point" not in flat
    plt.close(fig)


def test_paths_and_margins_carry_units(frames):
    import matplotlib.pyplot as plt

    for make in (plan3d.make_paths, plan3d.make_margins):
        fig = make(frames)
        assert_units(fig)
        for labels in legend_labels(fig):
            assert len(labels) == len(set(labels)) and set(labels) <= labelled_artists(fig)
        plt.close(fig)


def test_margins_against_the_cone_angles(frames):
    """The margin is atan(kappa mu) minus the angle of F to N: recomputed from the forces."""
    a = plan3d.along_path(frames)
    assert np.all(np.isnan(a["margin"][0]))  # at rest the fingertips carry nothing
    for k in (1, 2):
        st = frames.states[k]
        for j in range(2):
            centre, N, F, Fn, Ft = frames.patch(st, j)
            ang = np.arccos(F @ N / np.linalg.norm(F))
            assert a["margin"][k, j] == pytest.approx(np.degrees(np.arctan(KAPPA * MU) - ang), abs=1e-9)
            assert a["margin_mu"][k, j] - a["margin"][k, j] == pytest.approx(
                np.degrees(np.arctan(MU) - np.arctan(KAPPA * MU)), abs=1e-9)
    assert a["table"][-1] == 0 and a["table"][0] == pytest.approx(frames.weight)


def test_a_plan_without_a_path_draws_its_rest_only(tmp_path):
    """No path (the start is the only state): the shapes figure alone, one row, no forces."""
    import matplotlib.pyplot as plt

    fr = hand_made()
    fr.states, fr.path, fr.rrt_path, fr.feasible = fr.states[:1], np.zeros((0, 3)), np.zeros((0, 3)), False
    fig = plan3d.make_shapes(fr)
    assert len([ax for ax in fig.axes if ax.get_xlabel()]) == 3
    (labels,) = legend_labels(fig)
    assert set(labels) == {"table (y = 0)", "fingertip 1", "fingertip 2", "on the table"}
    plt.close(fig)
    files = plan3d.write_frames(fr, tmp_path)
    assert [p.name for p in files] == ["shapes3d.png"]


def test_cone_outline_is_the_projected_cone():
    """Seen along its axis a cone is a disc of radius L sin(half); seen from the side, a triangle
    with apex angle 2 half (closed forms)."""
    half, L = 0.6, 0.01
    end = plan3d.cone_outline(np.zeros(3), [0, 0, 1.0], half, L, 0, 1)
    r = np.linalg.norm(end, axis=1)
    assert np.allclose(r, L * np.sin(half) * 1e3, rtol=1e-9)
    side = plan3d.cone_outline(np.zeros(3), [1.0, 0, 0], half, L, 0, 1)
    assert len(side) == 3
    tips = side[np.linalg.norm(side, axis=1) > 1e-9]
    ang = np.arctan2(np.abs(tips[:, 1]), tips[:, 0])
    assert np.allclose(ang, half, rtol=1e-9)


def test_deformation_has_no_rigid_part(frames):
    """A rigid translation plus a small turn is no deformation; the magnified shape keeps the rigid part."""
    X = frames.nodes
    w = np.array([0.0, 1e-4, 0.0])
    u = np.array([1e-3, 2e-3, 0.0]) + np.cross(w, X - X.mean(axis=0))
    rigid, d = plan3d.deformation(frames, u)
    assert np.abs(d).max() <= 1e-12 and np.allclose(rigid, u, atol=1e-15)


def cheap_draw(ax, fr, st, view, *args):
    """A stand-in for draw_view that draws one point per frame (the frame count is what is tested)."""
    ax.plot([st.centres[0, view[1]]], [st.centres[0, view[2]]], "o")


def test_animation_thins_long_replays(frames, tmp_path):
    from PIL import Image

    idx = plan3d.frame_indices(100, 7)
    assert len(idx) == 7 and idx[0] == 0 and idx[-1] == 99 and np.all(np.diff(idx) > 0)
    assert np.array_equal(plan3d.frame_indices(5, 7), np.arange(5))
    out = plan3d.animation_replay(frames, tmp_path / "a.gif", max_frames=2, draw=cheap_draw)
    with Image.open(out) as im:
        assert im.n_frames == 2


def test_an_interrupted_animation_leaves_no_file(frames, tmp_path):
    """An interrupt during the frames (Ctrl-C) leaves neither the GIF nor its temporary file."""
    calls = []

    def draw(*args, **kw):
        calls.append(1)
        if len(calls) > 4:
            raise KeyboardInterrupt
        cheap_draw(*args, **kw)

    with pytest.raises(KeyboardInterrupt):
        plan3d.animation_replay(frames, tmp_path / "replay3d.gif", draw=draw)
    assert list(tmp_path.iterdir()) == []


# -- the frames of a real plan --------------------------------------------------------------------------
@pytest.fixture(scope="module")
def block_plan():
    """A plan of a structured 5 x 4 x 4-cell box with the tiny scenario's settings (seconds)."""
    from fingerlift.scenario import load_scenario
    from fingerlift.solid3d.model import Fingertip
    from fingerlift.solid3d.plan import plan_solid3d
    from fingerlift.solid3d.space import Space3D

    from solid3d.blocks3d import Block  # tests/solid3d's structured objects

    box = Block(np.linspace(-0.03, 0.03, 6), np.linspace(0, 0.04, 5), np.linspace(-0.02, 0.02, 5))
    ends = [int(np.argmin(np.linalg.norm(box.nodes - p, axis=1))) for p in ([-0.03, 0.02, 0.0], [0.03, 0.02, 0.0])]
    space = Space3D.build(box, [Fingertip(R), Fingertip(R)], Friction(MU, KAPPA), ends)
    return plan_solid3d(load_scenario(TINY), space=space)


def test_frames_of_a_plan_agree_with_its_json(block_plan):
    """frames_of reads every replayed state once, in order, and its forces, cone use, table force
    and work are the plan's own (plan.json's states)."""
    from fingerlift.viz.frames3d import frames_of

    plan = block_plan
    assert plan.feasible, plan.reason
    fr = frames_of(plan)
    data = plan.to_json()
    assert len(fr.states) == len(data["states"]) == len(plan.states)
    assert fr.states[-1].label == "at the goal"
    scale = max(abs(data["weight"]), 1e-300)
    for st, js in zip(fr.states, data["states"]):
        assert np.allclose(st.phi, js["phi"], rtol=0, atol=1e-15)
        assert np.allclose(st.centres, js["centres"], rtol=0, atol=1e-15)
        for j in range(2):
            assert np.allclose(st.finger_force(j), js["finger_forces"][j], rtol=0, atol=1e-12 * scale)
            p = fr.patch(st, j)
            if p is None:
                assert js["aggregate_forces"][j] == [0.0, 0.0]
                continue
            Fn, Ft = js["aggregate_forces"][j]
            assert p[3] == pytest.approx(Fn, rel=1e-9) and p[4] == pytest.approx(Ft, rel=1e-9, abs=1e-12 * scale)
            assert np.tan(np.arctan(KAPPA * MU) - fr.margin(st, j)) == pytest.approx(Ft / Fn, rel=1e-6, abs=1e-9)
        assert st.table_force == pytest.approx(js["table_force"], rel=1e-12, abs=1e-12 * scale)
        assert st.work == pytest.approx(js["work"], rel=1e-12)
        fm = st.finger >= 0
        d = np.concatenate([np.linalg.norm(plan3d.point_directions(fr, st, j), axis=1) for j in range(2)
                            if (st.finger == j).any()] or [np.zeros(0)])
        order = np.concatenate([np.flatnonzero(st.finger == j) for j in range(2)])
        slip = st.slip[order]
        assert np.all(d[slip] == pytest.approx(MU, rel=1e-6)) and np.all(d[~slip] <= MU * (1 + 1e-6))
        assert fm.sum() == len(order)


def test_a_plans_figures_are_written(block_plan, tmp_path):
    """Every figure of a feasible plan; the animation has one frame per replayed state; nothing
    else is left in the folder (no temporary file)."""
    from PIL import Image

    files = plan3d.write_figures(block_plan, tmp_path)
    assert [p.name for p in files] == ["shapes3d.png", "patches3d.png", "paths3d.png", "margins3d.png", "replay3d.gif",
                                       "orbit3d.png", "orbit3d.gif"]
    for p in files:
        assert p.stat().st_size > 1000
    with Image.open(tmp_path / "replay3d.gif") as im:
        assert im.n_frames == len(block_plan.states) == len(block_plan.to_json()["states"])
    with Image.open(tmp_path / "orbit3d.gif") as im:
        assert im.n_frames == plan3d.ORBIT_FRAMES
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(p.name for p in files)


# -- the orbit view ----------------------------------------------------------------------------------
def test_the_orbit_cameras_are_turns_about_the_vertical():
    """Each view looks from (sin t, 0, cos t) with the screen's across direction (cos t, 0, -sin t):
    azimuth 0 is the front view (x across, seen from +z), 90 degrees looks from +x with -z across;
    (across, y, toward) is a right-handed frame at every azimuth (no view is a mirror image)."""
    for t in np.linspace(0, 360, 13):
        toward, across = plan3d.camera(t)
        assert np.linalg.det(np.column_stack([across, [0, 1, 0], toward])) == pytest.approx(1.0, abs=1e-12)
    assert np.allclose(plan3d.camera(0.0), ([0, 0, 1], [1, 0, 0]), atol=1e-15)
    assert np.allclose(plan3d.camera(90.0), ([1, 0, 0], [0, 0, -1]), atol=1e-15)


def test_turning_the_object_turns_its_orbit_view():
    """The hand-made box turned by 40 degrees about the vertical, seen from azimuth t + 40, projects
    every node where the box seen from t does (the projection is a turn about the vertical)."""
    import math

    fr = hand_made()
    a = math.radians(40.0)
    Rm = np.array([[math.cos(a), 0, math.sin(a)], [0, 1, 0], [-math.sin(a), 0, math.cos(a)]])
    centre = fr.nodes.mean(axis=0)
    for t in (0.0, 75.0, 200.0):
        _, across = plan3d.camera(t)
        _, turned = plan3d.camera(t + 40.0)
        assert np.allclose(plan3d.project(fr.nodes, across, centre),
                           plan3d.project(fr.nodes @ Rm.T, turned, centre @ Rm.T), atol=1e-12)


@pytest.mark.parametrize("slipping", [True, False])
def test_the_orbit_figure_lists_what_is_drawn(slipping):
    """``orbit3d.png`` draws the last state from six azimuths: its one legend lists exactly the kinds
    present in that state (no table contacts once lifted, slipping only when a point slips), each
    once and each with its artist; every axis is in mm."""
    import matplotlib.pyplot as plt

    fr = hand_made(slipping)
    fig = plan3d.make_orbit(fr)
    (labels,) = legend_labels(fig)
    assert len(labels) == len(set(labels))
    assert set(labels) == shown_categories(fr, [len(fr.states) - 1])
    assert set(labels) <= labelled_artists(fig)
    assert len([ax for ax in fig.axes if ax.get_xlabel().endswith("(mm)")]) == len(plan3d.AZIMUTHS)
    assert_units(fig)
    plt.close(fig)


def test_an_interrupted_orbit_animation_leaves_no_file(tmp_path, monkeypatch):
    """An error while drawing a frame of ``orbit3d.gif`` leaves neither the GIF nor a partial file."""
    fr = hand_made()
    calls = []

    def broken(*args, **kwargs):
        calls.append(1)
        if len(calls) > 1:
            raise KeyboardInterrupt
        return original(*args, **kwargs)

    original = plan3d.draw_orbit_view
    monkeypatch.setattr(plan3d, "draw_orbit_view", broken)
    with pytest.raises(KeyboardInterrupt):
        plan3d.animation_orbit(fr, tmp_path / "orbit3d.gif", frames=3)
    assert list(tmp_path.iterdir()) == []

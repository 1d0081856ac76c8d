"""Scenario validation: every rule gives exit status 2, names the key, and writes nothing."""

import json
import re

import numpy as np
import pytest
from conftest import EXAMPLES, hollow_dict

import fingerlift as fl
from fingerlift.cli import main


def to_toml(d: dict) -> str:
    def val(v):
        if isinstance(v, str):
            return json.dumps(v)
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, (list, tuple)):
            return "[" + ", ".join(val(x) for x in v) + "]"
        return repr(v)

    lines = [f"{k} = {val(v)}" for k, v in d.items() if not isinstance(v, dict)]
    for k, v in d.items():
        if isinstance(v, dict):
            lines.append(f"\n[{k}]")
            lines += [f"{kk} = {val(vv)}" for kk, vv in v.items()]
    return "\n".join(lines) + "\n"


def run_bad(tmp_path, capsys, data=None, text=None):
    """Run `fingerlift plan` on a bad scenario; return (status, stderr) and check DIR is untouched."""
    path = tmp_path / "bad.toml"
    path.write_text(text if text is not None else to_toml(data))
    out = tmp_path / "out"
    out.mkdir()
    (out / "plan.json").write_text("earlier result")
    status = main(["plan", str(path), "--out", str(out), "--no-figures"])
    err = capsys.readouterr().err
    assert (out / "plan.json").read_text() == "earlier result"
    assert sorted(p.name for p in out.iterdir()) == ["plan.json"]
    assert "Traceback" not in err
    assert len(err.strip().splitlines()) <= 3
    return status, err


def with_(section, **values):
    d = hollow_dict()
    d[section] = {**d[section], **values}
    return d


def without(section, key):
    d = hollow_dict()
    d[section] = {k: v for k, v in d[section].items() if k != key}
    return d


POLY = [[0.0, 0.0], [0.1, 0.0], [0.1, 0.06], [0.0, 0.06]]
POLY_FINGERS = [[0.0, 0.03], [0.1, 0.03]]


def poly(vertices=None, **values):
    """A hollow polygon scenario (the box POLY unless ``vertices`` is given)."""
    d = hollow_dict(grasp={"fingers": POLY_FINGERS})
    d["object"] = {k: v for k, v in d["object"].items() if k not in ("width", "height")}
    d["object"].update(shape="polygon", nodes=40, **values)
    if vertices is not False:
        d["object"]["vertices"] = POLY if vertices is None else vertices
    return d


def solid_without_radius():
    d = hollow_dict()
    d["object"] = {k: v for k, v in d["object"].items() if k != "wall"} | {"kind": "solid"}
    return d

BAD = {
    "width <= 0": (with_("object", width=-0.1), "object.width"),
    "height zero": (with_("object", height=0.0), "object.height"),
    "depth <= 0": (with_("object", depth=0.0), "object.depth"),
    "wall <= 0": (with_("object", wall=-1e-3), "object.wall"),
    "wall too thick": (with_("object", wall=0.03), "object.wall"),
    "wall missing": (without("object", "wall"), "object.wall"),
    "nodes < 8": (with_("object", nodes=6), "object.nodes"),
    "nodes not int": (with_("object", nodes="many"), "object.nodes"),
    "young <= 0": (with_("material", young=0.0), "material.young"),
    "density <= 0": (with_("material", density=-5.0), "material.density"),
    "poisson >= 0.5": (with_("material", poisson=0.5), "material.poisson"),
    "poisson <= -1": (with_("material", poisson=-1.0), "material.poisson"),
    "kappa > 1": (with_("grasp", kappa=1.5), "grasp.kappa"),
    "kappa = 0": (with_("grasp", kappa=0.0), "grasp.kappa"),
    "kappa a string": (with_("grasp", kappa="0.9"), "grasp.kappa"),
    "mu < 0": (with_("grasp", mu=-0.1), "grasp.mu"),
    "finger off the outline": (with_("grasp", fingers=[[-0.082, 0.057], [0.3, 0.3]]), "grasp.fingers"),
    "fingers on one node": (with_("grasp", fingers=[[0.082, 0.057], [0.0821, 0.0571]]), "grasp.fingers"),
    "one finger only": (with_("grasp", fingers=[[0.082, 0.057]]), "grasp.fingers"),
    "unknown top-level key": ({**hollow_dict(), "colour": "red"}, "colour"),
    "unknown object key": (with_("object", radius=0.1), "object.radius"),
    "unknown grasp key": (with_("grasp", friction=0.5), "grasp.friction"),
    "unknown planner key": ({**hollow_dict(), "planner": {"iterations": 5}}, "planner.iterations"),
    "bad kind": (with_("object", kind="liquid"), "object.kind"),
    "solid without finger radius": (solid_without_radius(), "grasp.finger_radius"),
    "hollow with a solid's key": (with_("object", max_area=1e-5), "object.max_area"),
    "hollow with grading": (with_("object", grading=True), "object.grading"),
    "polygon, self-intersecting": (poly([[0, 0], [0.1, 0.06], [0.1, 0], [0, 0.06]]), "object.vertices"),
    "polygon, repeated vertex": (poly(POLY[:2] + [POLY[1]] + POLY[2:]), "object.vertices"),
    "polygon, collinear": (poly([[0, 0], [0.05, 0], [0.1, 0]]), "object.vertices"),
    "polygon, too few vertices": (poly([[0, 0], [0.1, 0]]), "object.vertices"),
    "polygon without vertices": (poly(False), "object.vertices"),
    "polygon with a width": (poly(width=0.1), "object.width"),
    "negative seed": ({**hollow_dict(), "seed": -1}, "seed"),
    "max_iterations zero": ({**hollow_dict(), "planner": {"max_iterations": 0}}, "planner.max_iterations"),
}


@pytest.mark.parametrize("rule", sorted(BAD))
def test_bad_value_exits_2_naming_the_key(rule, tmp_path, capsys):
    data, key = BAD[rule]
    status, err = run_bad(tmp_path, capsys, data=data)
    assert status == 2, err
    assert key in err, err
    assert "bad.toml" in err


def test_invalid_toml_and_missing_file(tmp_path, capsys):
    status, err = run_bad(tmp_path, capsys, text="[object\nkind = ")
    assert status == 2 and "invalid TOML" in err and "bad.toml" in err
    status = main(["plan", str(tmp_path / "nope.toml"), "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert status == 2 and "nope.toml" in err and not (tmp_path / "o").exists()


def test_shipped_examples_load():
    for path in sorted(EXAMPLES.glob("*.toml")):
        sc = fl.load_scenario(path)
        assert sc.finger_nodes[0] != sc.finger_nodes[1]


def test_ellipse_is_placed_on_its_supports_and_fingers_snap_symmetrically(ellipse):
    pts = ellipse.outline
    s1, s2 = ellipse.support_nodes
    assert pts[s1, 1] == pytest.approx(0, abs=1e-15) and pts[s2, 1] == pytest.approx(0, abs=1e-15)
    assert pts[:, 1].min() >= -1e-12
    f1, f2 = ellipse.finger_nodes
    assert pts[f1] == pytest.approx(pts[f2] * np.array([-1, 1]), abs=1e-12)


def test_clockwise_polygon_is_reoriented_and_keeps_its_corners():
    sc = fl.Scenario.from_dict(poly(POLY[::-1]))
    from fingerlift.geometry import signed_area

    assert signed_area(sc.outline) > 0
    for corner in POLY:
        assert np.min(np.hypot(*(sc.outline - corner).T)) < 1e-12
    assert len(sc.outline) == 40
    assert sc.outline[list(sc.support_nodes), 1] == pytest.approx([0, 0])


# -- limits with grading ----------------------------------------------------------------------
def _graded(**over):
    import tomllib

    d = tomllib.loads((EXAMPLES / "ellipse_solid_area.toml").read_text())
    return {**d, "object": {**d["object"], **over}}


@pytest.mark.parametrize("over", [{}, {"patch_nodes": 16}, {"grading_growth": 0.05}])
def test_the_graded_estimate_bounds_the_graded_mesh(over):
    """The estimate of a graded mesh (patch_nodes, grading_growth included) is an upper one within
    a factor of two (the boundary nodes within 10 % below, 50 % above), against the mesh actually built."""
    sc = fl.Scenario.from_dict(_graded(**over))
    nodes, tris = sc.graded_estimate()
    actual = len(sc.build_object().triangles)
    assert actual <= tris <= 2 * actual
    assert 0.9 * len(sc.outline) <= nodes <= 1.5 * len(sc.outline)


def _solid(**obj):
    import tomllib

    d = tomllib.loads((EXAMPLES / "ellipse_solid.toml").read_text())
    return {**d, "object": {**d["object"], **obj}}


@pytest.mark.parametrize("outline", ["ellipse 2:1", "ellipse 3:1", "rectangle"])
def test_the_triangle_estimate_follows_the_outlines_area_and_perimeter(outline):
    """The ungraded estimate is the documented 1.6 area / (sqrt(3)/4 (P / nodes)^2), with the
    outline's area and perimeter P from closed forms: an ellipse's P = 4 a E(1 - b^2/a^2) (the
    complete elliptic integral), a rectangle's 2 (w + h)."""
    from scipy.special import ellipe

    if outline.startswith("ellipse"):
        w, h = {"ellipse 2:1": (0.12, 0.06), "ellipse 3:1": (0.15, 0.05)}[outline]
        d = _solid(width=w, height=h)
        d["grasp"] = {**d["grasp"], "fingers": [[-w / 2, h / 2], [w / 2, h / 2]]}
        a, b = w / 2, h / 2
        area, perimeter = np.pi * a * b, 4 * a * ellipe(1 - (b / a) ** 2)
    else:
        d = _solid()
        d["object"] = {k: v for k, v in d["object"].items() if k not in ("width", "height")}
        d["object"].update(shape="polygon", vertices=POLY, nodes=40)
        d["grasp"] = {**d["grasp"], "fingers": POLY_FINGERS}
        area, perimeter = 0.1 * 0.06, 2 * (0.1 + 0.06)
    sc = fl.Scenario.from_dict(d)
    expected = 1.6 * area / (np.sqrt(3) / 4 * (perimeter / d["object"]["nodes"]) ** 2)
    assert sc.estimated_triangles() == pytest.approx(expected, rel=2e-3)


def test_the_graded_triangle_limit_admits_its_own_value_and_refuses_one_less():
    """[limits] triangles is the most triangles a mesh's estimate may reach: the graded estimate
    a refusal names is itself admitted as the limit, and one less is refused."""
    base = fl.Scenario.from_dict(_graded())
    ungraded = base.estimated_triangles()  # admitted by the ungraded check, refused by the graded one
    with pytest.raises(fl.ScenarioError) as err:
        fl.Scenario.from_dict({**_graded(), "limits": {"triangles": ungraded}})
    said = re.search(r"graded mesh would have about ([\d,]+) triangles", str(err.value))
    assert said, str(err.value)
    tris = int(said.group(1).replace(",", ""))
    assert tris > ungraded
    assert fl.Scenario.from_dict({**_graded(), "limits": {"triangles": tris}}).spec.limits.triangles == tris
    with pytest.raises(fl.ScenarioError, match=r"graded mesh would have about"):
        fl.Scenario.from_dict({**_graded(), "limits": {"triangles": tris - 1}})


@pytest.mark.parametrize("over, key, limit", [({"patch_nodes": 1000}, "object.patch_nodes", "triangles"),
                                              ({"grading_growth": 1e-6}, "object.grading_growth", "memory_mb")])
def test_grading_that_would_exhaust_memory_is_refused_up_front(over, key, limit):
    """patch_nodes = 1000 (once "about 701 triangles", then 6.8 GB) and grading_growth = 1e-6 (60,670
    triangles, a 2 GB condensation) are refused when the scenario is read, in well under a second,
    naming the key and the limit."""
    import time

    t0 = time.process_time()
    with pytest.raises(fl.ScenarioError, match=rf"{key}: .*\[limits\] {limit}"):
        fl.Scenario.from_dict(_graded(**over))
    assert time.process_time() - t0 < 5.0


def test_a_fingertip_far_smaller_than_the_object_is_refused():
    """finger_radius = 1e-6 m on a solid ran for more than 15 minutes without a line (the contact
    simulation moves a fingertip by at most half its radius a step): refused, naming the key, the
    bound and the number of steps; the bound's step fraction is the contact model's."""
    import fingerlift.scenario as scenario_module
    from fingerlift.solid.contact import MAX_STEP_RADIUS

    assert scenario_module.MAX_STEP_RADIUS == MAX_STEP_RADIUS
    d = _graded()
    d["grasp"] = {**d["grasp"], "finger_radius": 1e-6}
    with pytest.raises(fl.ScenarioError, match=r"grasp.finger_radius: must be at least 0.001 of the object's size"):
        fl.Scenario.from_dict(d)
    d["grasp"]["finger_radius"] = 2e-3 * fl.Scenario.from_dict(_graded()).size
    fl.Scenario.from_dict(d)


def test_a_ring_whose_linear_rest_state_sags_beyond_half_its_size_is_warned_about(tmp_path, capsys):
    """E = 1e4 Pa on the paper's ring lies inside the stiffness range, but its linear resting state
    sags 357 times the ring's size (58 m below the table): the warning names material.young and the
    sag, and `fingerlift show` prints it before it works; the paper's ring (0.071 L) gets none; the
    sag is re-measured independently (the support-pinned solve of K u = G)."""
    import scipy.sparse.linalg as spla

    sc = fl.load_scenario(EXAMPLES / "ellipse_hollow.toml")
    assert sc.linear_sag() == pytest.approx(0.0714 * sc.size, rel=1e-2) and sc.rest_warning() is None
    d = sc.to_dict()
    d["material"]["young"] = 1e4
    soft = fl.Scenario.from_dict(d)
    assert re.search(r"material.young = 10000 Pa is too soft .*sags by 58.5 m, 357 times its size", soft.rest_warning())
    obj = soft.build_object()
    K, G = obj.stiffness().tocsc(), obj.gravity()
    s1, s2 = soft.support_nodes
    free = np.setdiff1d(np.arange(K.shape[0]), [2 * s1, 2 * s1 + 1, 2 * s2 + 1])
    u = np.zeros(K.shape[0])
    u[free] = spla.spsolve(K[free][:, free], G[free])
    assert np.abs(u).max() == pytest.approx(soft.linear_sag(), rel=1e-9)
    path = tmp_path / "soft.toml"
    path.write_text((EXAMPLES / "ellipse_hollow.toml").read_text().replace("young = 5e7", "young = 1e4"))
    assert fl.load_scenario(path).spec.material.young == 1e4
    assert main(["show", str(path), "--out", str(tmp_path / "show")]) == 0
    assert "warning: material.young = 10000 Pa is too soft" in capsys.readouterr().err


def test_a_utf8_byte_order_mark_is_accepted(tmp_path):
    """A scenario saved with a UTF-8 byte-order mark (some editors write one) reads as without it."""
    text = (EXAMPLES / "ellipse_hollow.toml").read_text()
    path = tmp_path / "bom.toml"
    path.write_bytes(b"\xef\xbb\xbf" + text.encode())
    assert fl.load_scenario(path).to_dict() == fl.load_scenario(EXAMPLES / "ellipse_hollow.toml").to_dict()


def test_the_seed_is_the_scenarios_and_plans_repeat_with_it():
    """``Scenario.seed`` is the file's seed (an int), and planning without a seed is planning with it."""
    from fingerlift.plan import plan

    sc = fl.Scenario.from_dict({**hollow_dict(), "seed": 7})
    assert sc.seed == 7 and isinstance(sc.seed, int)
    a = plan(sc, do_replay=False).to_json()
    b = plan(sc, seed=7, do_replay=False).to_json()
    assert a["path"] == b["path"]


def test_the_replay_limit_admits_its_own_value_and_refuses_one_more():
    """[limits] replay_states is the most [replay] states_per_segment allowed: equal is accepted."""
    from fingerlift.errors import ScenarioError

    at = {**hollow_dict(), "replay": {"states_per_segment": 40}, "limits": {"replay_states": 40}}
    assert fl.Scenario.from_dict(at).spec.replay.states_per_segment == 40
    with pytest.raises(ScenarioError) as err:
        fl.Scenario.from_dict({**at, "replay": {"states_per_segment": 41}})
    assert err.value.key == "replay.states_per_segment"


def test_the_replay_default_is_the_documented_one():
    """docs/scenario.md's [replay] table states the default of states_per_segment: a scenario
    without [replay] gets that value."""
    from conftest import ROOT

    text = (ROOT / "docs" / "scenario.md").read_text()
    row = re.search(r"^\| `states_per_segment` \| integer \| - \| `(\d+)` \|", text, re.M)
    assert row, "docs/scenario.md lists states_per_segment with its default"
    assert "replay" not in hollow_dict()
    assert fl.Scenario.from_dict(hollow_dict()).spec.replay.states_per_segment == int(row.group(1))


@pytest.mark.parametrize("growth", [0.05, 0.003])
def test_the_graded_node_estimate_is_at_most_the_finest_spacing_along_the_whole_boundary(growth):
    """Each graded point adds at most the nodes its finest spacing h0_k would put along the whole
    boundary beyond the coarse ones, however slowly its spacing grows (h_k >= h0_k): the estimate
    is at most nodes + sum_k P (1 / h0_k - 1 / coarse), P the outline's perimeter."""
    d = {**_graded(grading_growth=growth), "limits": {"memory_mb": 10**9, "triangles": 10**12}}
    sc = fl.Scenario.from_dict(d)  # the estimate only: no mesh is built
    nodes, _ = sc.graded_estimate()
    gr = sc.grading
    perimeter = float(np.hypot(*(np.roll(sc.outline, -1, axis=0) - sc.outline).T).sum())
    bound = d["object"]["nodes"] + sum(perimeter * (1 / h0 - 1 / gr.coarse) for h0 in gr.fine_spacing())
    assert d["object"]["nodes"] < nodes <= bound

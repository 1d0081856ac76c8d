"""Scenario validation: every rule gives exit status 2, names the key, and writes nothing."""

import json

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

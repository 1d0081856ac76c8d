"""3-D scenarios (kind = "solid3d"): the examples load, bad input exits 2 naming the file or
key, within seconds (a huge mesh is refused from its header), surface checks and repair,
``fingerlift show`` draws the rest, and docs/scenario.md lists the 3-D keys."""

from __future__ import annotations

import os
import sys
import time
import tomllib
from pathlib import Path

import numpy as np
import pytest

import fingerlift as fl
from fingerlift.cli import main
from fingerlift.errors import ScenarioError

pytest.importorskip("gmsh")  # the extra fingerlift[solid3d]: the mesher ...
pytest.importorskip("meshio")  # ... and the surface-file reader

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples" / "solid3d"
sys.path.insert(0, str(Path(__file__).resolve().parent))

BOX = {
    "object": {"kind": "solid3d", "shape": "box", "size": [0.04, 0.03, 0.03], "max_edge": 0.01},
    "material": {"young": 1e5, "poisson": 0.3, "density": 100.0},
    "grasp": {"mu": 0.8, "kappa": 0.9, "fingers": [[-0.02, 0.015, 0.0], [0.02, 0.015, 0.0]], "finger_radius": 0.005},
}
#: a closed tetrahedron's surface, outward
TET_POINTS = np.array([[0.0, 0, 0], [0.04, 0, 0], [0, 0.04, 0], [0, 0, 0.04]])
TET_FACES = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])


def with_(data: dict, section: str, **values) -> dict:
    out = {k: dict(v) for k, v in data.items()}
    out[section].update(values)
    return out


def write_stl(path: Path, points: np.ndarray, faces: np.ndarray) -> Path:
    tri = points[faces]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    rec = np.zeros(len(faces), dtype=[("n", "<f4", 3), ("v", "<f4", (3, 3)), ("a", "<u2")])
    rec["n"], rec["v"] = n, tri
    path.write_bytes(b"\0" * 80 + np.uint32(len(faces)).tobytes() + rec.tobytes())
    return path


def mesh_scenario(tmp_path: Path, stl: str, **obj) -> Path:
    path = tmp_path / "scan.toml"
    extra = "".join(f"{k} = {str(v).lower() if isinstance(v, bool) else v}\n" for k, v in obj.items())
    path.write_text(f"""[object]
kind = "solid3d"
shape = "mesh"
file = "{stl}"
{extra}
[material]
young = 1e5
density = 100.0

[grasp]
mu = 0.5
kappa = 0.9
fingers = [[-0.01, 0.01, -0.02], [-0.02, 0.01, -0.005]]
finger_radius = 0.003
""")
    return path


def run(args, capsys):
    code = main(args)
    return code, capsys.readouterr().err


@pytest.mark.parametrize("name", ["sponge_block", "soft_ellipsoid", "paper_cup", "potato_scan"])
def test_the_examples_load(name):
    sc = fl.load_scenario(EXAMPLES / f"{name}.toml")
    assert sc.kind == "solid3d" and isinstance(sc, fl.Scenario)
    # each fingertip touches the undeformed surface at its contact point and lies outside it
    g = sc.spec.grasp
    assert np.allclose(sc.distance(sc.finger_points), 0, atol=1e-6 * sc.size)
    assert np.allclose(sc.distance(sc.finger_centres), g.finger_radius, rtol=1e-3)


def test_replace_keeps_the_kind_and_unknown_keys_get_a_hint():
    sc = fl.Scenario.from_dict(BOX)
    assert sc.replace(grasp={"mu": 0.4}).spec.grasp.mu == 0.4
    with pytest.raises(ScenarioError, match=r"unknown key object\.sise; did you mean size\?") as err:
        fl.Scenario.from_dict(with_(BOX, "object", sise=1.0))
    assert err.value.key == "object.sise"


@pytest.mark.parametrize("section, values, key, words", [
    ("grasp", {"fingers": [[0.0, 0.015, 0.0], [0.02, 0.015, 0.0]]}, "grasp.fingers", "inside the object"),
    ("grasp", {"fingers": [[-0.05, 0.015, 0.0], [0.02, 0.015, 0.0]]}, "grasp.fingers", "not on the surface"),
    ("grasp", {"finger_radius": 0.03}, "grasp.finger_radius", "larger than the object"),
    ("grasp", {"fingers": [[-0.02, 0.015, 0.0], [0.02, 0.015]]}, "grasp.fingers[1][2]", "Field required"),
    ("object", {"radius": 0.01}, "object.radius", "not a key of shape = 'box'"),
    ("object", {"max_edge": 0.0002}, "object.max_edge", "[limits] tetrahedra"),
    ("object", {"shape": "cylinder", "size": None, "radius": 0.01, "length": 0.04, "wall": 0.002},
     "object.wall", "axis = 'y'"),
    ("material", {"young": 1.0}, "material", "too soft"),
])
def test_bad_keys_name_the_key(section, values, key, words):
    data = with_(BOX, section, **values)
    data[section] = {k: v for k, v in data[section].items() if v is not None}
    with pytest.raises(ScenarioError) as err:
        fl.Scenario.from_dict(data)
    assert err.value.key == key and words in str(err.value)


@pytest.mark.parametrize("grasp, key", [
    ('fingers = [[0.0, 0.015, 0.0], [0.02, 0.015, 0.0]]\nfinger_radius = 0.005', "grasp.fingers"),
    ('fingers = [[-0.02, 0.015, 0.0], [0.02, 0.015, 0.0]]\nfinger_radius = 0.03', "grasp.finger_radius"),
])
def test_a_fingertip_inside_or_larger_than_the_object_exits_2_within_seconds(tmp_path, capsys, grasp, key):
    path = tmp_path / "box.toml"
    path.write_text(f"""[object]
kind = "solid3d"
shape = "box"
size = [0.04, 0.03, 0.03]
max_edge = 0.01
[material]
young = 1e5
density = 100.0
[grasp]
mu = 0.8
kappa = 0.9
{grasp}
""")
    t = time.perf_counter()
    code, err = run(["show", str(path), "--out", str(tmp_path / "out")], capsys)
    assert code == 2 and key in err and "Traceback" not in err and len(err.strip().splitlines()) == 1, err
    assert time.perf_counter() - t < 10


def test_a_non_closed_stl_exits_2_naming_the_file_and_repair_closes_it(tmp_path, capsys):
    write_stl(tmp_path / "open.stl", TET_POINTS, TET_FACES[:3])
    path = mesh_scenario(tmp_path, "open.stl")
    code, err = run(["show", str(path), "--out", str(tmp_path / "out")], capsys)
    assert code == 2 and "open.stl" in err and "not closed" in err and "repair = true" in err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    sc = fl.load_scenario(mesh_scenario(tmp_path, "open.stl", repair=True))
    assert sc.surface_report.holes_filled == 1 and len(sc.surface[1]) == 6


def test_surface_checks_orientation_pieces_and_manifoldness(tmp_path):
    mixed = TET_FACES.copy()
    mixed[1] = mixed[1][[0, 2, 1]]
    write_stl(tmp_path / "mixed.stl", TET_POINTS, mixed)
    with pytest.raises(ScenarioError, match="not consistently oriented"):
        fl.load_scenario(mesh_scenario(tmp_path, "mixed.stl"))
    assert fl.load_scenario(mesh_scenario(tmp_path, "mixed.stl", repair=True)).surface_report.flipped == 1
    write_stl(tmp_path / "inward.stl", TET_POINTS, TET_FACES[:, [0, 2, 1]])  # inward throughout: reversed
    assert fl.load_scenario(mesh_scenario(tmp_path, "inward.stl")).surface_report.reversed
    two = np.vstack([TET_POINTS, TET_POINTS + [0.1, 0, 0]])
    write_stl(tmp_path / "two.stl", two, np.vstack([TET_FACES, TET_FACES + 4]))
    with pytest.raises(ScenarioError, match="2 separate pieces"):
        fl.load_scenario(mesh_scenario(tmp_path, "two.stl"))
    fin = np.vstack([TET_FACES, [[0, 1, 2]]])  # a third triangle on the edges of the base
    pts = np.vstack([TET_POINTS, [[0.02, -0.03, 0.0]]])
    write_stl(tmp_path / "fin.stl", pts, np.vstack([TET_FACES, [[0, 1, 4]]]))
    with pytest.raises(ScenarioError, match="not manifold"):
        fl.load_scenario(mesh_scenario(tmp_path, "fin.stl"))
    del fin
    write_stl(tmp_path / "mm.stl", TET_POINTS * 1e3, TET_FACES)  # millimetres read as metres
    with pytest.raises(ScenarioError, match="object.scale"):
        fl.load_scenario(mesh_scenario(tmp_path, "mm.stl"))
    assert fl.load_scenario(mesh_scenario(tmp_path, "mm.stl", scale=0.001)).size == pytest.approx(0.04)


def test_a_binary_file_that_is_no_mesh_exits_2(tmp_path, capsys):
    rng = np.random.default_rng(np.random.SeedSequence(1))
    for name in ("noise.stl", "noise.ply", "noise.obj"):
        (tmp_path / name).write_bytes(rng.integers(0, 256, 5000, dtype=np.uint8).tobytes())
        code, err = run(["show", str(mesh_scenario(tmp_path, name)), "--out", str(tmp_path / "out")], capsys)
        assert code == 2 and name in err and "Traceback" not in err, err


def test_a_mesh_of_1e8_triangles_is_refused_from_its_header_within_seconds(tmp_path, capsys):
    huge = tmp_path / "huge.stl"
    n = 10**8
    with open(huge, "wb") as fh:  # a sparse file of 5 GB: the header and the right length
        fh.write(b"\0" * 80 + np.uint32(n).tobytes())
        fh.truncate(84 + 50 * n)
    t = time.perf_counter()
    code, err = run(["show", str(mesh_scenario(tmp_path, "huge.stl")), "--out", str(tmp_path / "out")], capsys)
    assert code == 2 and "huge.stl" in err and "surface_triangles" in err and "100,000,000" in err
    assert time.perf_counter() - t < 10
    big = tmp_path / "big.obj"
    big.write_bytes(b"v 0 0 0\n" * 10)
    with open(big, "ab") as fh:
        fh.truncate(200_000_000)
    code, err = run(["show", str(mesh_scenario(tmp_path, "big.obj")), "--out", str(tmp_path / "out")], capsys)
    assert code == 2 and "file_bytes" in err


def test_show_draws_the_rest_and_sweep_refuses_a_stride(tmp_path, capsys):
    path = tmp_path / "box.toml"
    import json

    lines = ['[object]', 'kind = "solid3d"', 'shape = "box"', "size = [0.04, 0.03, 0.03]", "max_edge = 0.01",
             "[material]", "young = 1e5", "density = 100.0", "[grasp]", "mu = 0.8", "kappa = 0.9",
             "fingers = [[-0.02, 0.015, 0.0], [0.02, 0.015, 0.0]]", "finger_radius = 0.005"]
    path.write_text("\n".join(lines) + "\n")
    assert fl.Scenario.from_dict(tomllib.loads(path.read_text())).kind == "solid3d"
    code, _ = run(["show", str(path), "--out", str(tmp_path / "show"), "--patch"], capsys)
    assert code == 0
    assert (tmp_path / "show" / "rest.png").stat().st_size > 10_000
    assert (tmp_path / "show" / "patch.png").stat().st_size > 10_000  # the pressed patch
    summary = json.loads((tmp_path / "show" / "summary.json").read_text())
    assert summary["kind"] == "solid3d" and np.isclose(sum(summary["table_forces"]), summary["weight"])
    patch = summary["pressed_patch"]
    assert patch["points"] == patch["sticking"] + patch["slipping"] > 0 and patch["normal_force"] > 0
    # plans of 3-D objects: tests/solid3d/test_plan3d.py; their sweeps: tests/sweep/test_sweep3d.py
    code, err = run(["sweep", str(path), "--out", str(tmp_path / "sweep.sqlite"), "--stride", "2"], capsys)
    assert code == 2 and "--stride" in err and "--points" in err and not (tmp_path / "sweep.sqlite").exists()


def test_the_doc_lists_every_3d_key():
    from test_scenario_doc import DOC

    import scenario_3d_doc

    text = DOC.read_text(encoding="utf-8")
    assert scenario_3d_doc.current(text) == scenario_3d_doc.generated(), \
        "docs/scenario.md is out of date: PYTHONPATH=src python tests/scenario_3d_doc.py --write"
    import re

    blocks = re.findall(r"```toml\n(.*?)```", text[text.index("## A 3-D object"):], flags=re.S)
    assert blocks and all(fl.Scenario.from_dict(tomllib.loads(b)).kind == "solid3d" for b in blocks)
    assert os.path.exists(EXAMPLES / "make_scan.py")


def test_the_replay_limit_admits_its_own_value_and_refuses_one_more():
    """[limits] replay_states is the most [replay] states_per_segment allowed: equal is accepted."""
    at = {**BOX, "replay": {"states_per_segment": 40}, "limits": {"replay_states": 40}}
    assert fl.Scenario.from_dict(at).spec.replay.states_per_segment == 40
    with pytest.raises(ScenarioError) as err:
        fl.Scenario.from_dict({**at, "replay": {"states_per_segment": 41}})
    assert err.value.key == "replay.states_per_segment"

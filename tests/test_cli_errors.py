"""The exit-status contract over bad inputs and bad output locations, table-driven.

Every case runs one command line and asserts: its exit status (2 for every bad input or
unusable output location), that stderr names the file, key or option, that there is no
traceback, and that nothing in the working folder changed: an earlier result in the output
folder stays byte-identical and no file or folder appears (a 0-byte store does not grow).
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from conftest import EXAMPLES, ROOT, hollow_dict
from test_scenario import POLY, POLY_FINGERS, to_toml

from fingerlift.cli import main
from fingerlift.output import MARKER

def manifest(command: str, files) -> bytes:
    """The manifest an earlier run of ``command`` that wrote ``files`` left (fingerlift.output)."""
    return json.dumps({"command": command, "files": sorted(files)}).encode()


EARLIER = {"plan.json": b'{"earlier": true}\n', "shapes.png": b"\x89PNG earlier", "replay.gif": b"GIF89a earlier",
           MARKER: manifest("plan", ["plan.json", "shapes.png", "replay.gif"])}


def snapshot(root: Path) -> dict:
    """Every path under ``root`` with its bytes (None for folders)."""
    return {str(p.relative_to(root)): (None if p.is_dir() else p.read_bytes()) for p in sorted(root.rglob("*"))}


def with_(section, **values):
    d = hollow_dict()
    d[section] = {**d[section], **values}
    return d


def toml_with(old: str, new: str) -> str:
    text = (EXAMPLES / "ellipse_hollow.toml").read_text()
    assert old in text
    return text.replace(old, new, 1)


def polygon(vertices) -> dict:
    d = hollow_dict(grasp={"fingers": POLY_FINGERS})
    d["object"] = {k: v for k, v in d["object"].items() if k not in ("width", "height")}
    d["object"].update(shape="polygon", nodes=40, vertices=vertices)
    return d


def solid(**object_values) -> dict:
    d = hollow_dict(grasp={"finger_radius": 0.01}, material={"young": 1e5, "density": 600.0})
    d["object"] = {k: v for k, v in d["object"].items() if k != "wall"} | {"kind": "solid", "nodes": 40}
    d["object"].update(object_values)
    return d


# name: (scenario file content (dict -> TOML, str -> text, bytes -> raw), command line with
#        {sc} {out} {store} {file} {tmp} placeholders, expected status, text expected in stderr)
PLAN = "plan {sc} --out {out} --no-figures -q"
CASES = {
    # unreadable or malformed scenario files
    "binary file": (b"\xff\xfe\x00\x01binary", PLAN, 2, "bad.toml: not a UTF-8"),
    "latin-1 file": ('name = "caf\xe9"\n'.encode("latin-1"), PLAN, 2, "bad.toml: not a UTF-8"),
    "empty file": (b"", PLAN, 2, "bad.toml: object"),
    "invalid TOML": ("[object\nkind = ", PLAN, 2, "invalid TOML"),
    "scenario is a folder": (None, "plan {tmp} --out {out}", 2, "cannot read file"),
    "scenario missing": (None, "plan {tmp}/nope.toml --out {out}", 2, "nope.toml"),
    # non-finite and absurd numbers
    "young = inf": (toml_with("young = 5e7", "young = inf"), PLAN, 2, "material.young: is not finite"),
    "young = nan": (toml_with("young = 5e7", "young = nan"), PLAN, 2, "material.young: is not finite"),
    "young = 1e300": (toml_with("young = 5e7", "young = 1e300"), PLAN, 2, "material.young"),
    "young = 1e-300": (toml_with("young = 5e7", "young = 1e-300"), PLAN, 2, "E h^3 / (rho g L^4)"),
    "too stiff for a ring": (toml_with("density = 1000", "density = 1e-9"), PLAN, 2, "material: young = 5e+07 Pa"),
    "density = inf": (toml_with("density = 1000", "density = inf"), PLAN, 2, "material.density: is not finite"),
    "density = 1e-300": (toml_with("density = 1000", "density = 1e-300"), PLAN, 2, "density = 1e-300 kg/m^3 is too stiff"),
    "solid too soft": (solid() | {"material": {"young": 10.0, "density": 600.0}}, PLAN, 2, "E / (rho g L)"),
    "wall = nan": (with_("object", wall=float("nan")), PLAN, 2, "object.wall: is not finite"),
    "depth = 1e9": (with_("object", depth=1e9), PLAN, 2, "object.depth"),
    "mu = inf": (with_("grasp", mu=float("inf")), PLAN, 2, "grasp.mu: is not finite"),
    "mu = 1e6": (with_("grasp", mu=1e6), PLAN, 2, "grasp.mu"),
    "kappa = nan": (with_("grasp", kappa=float("nan")), PLAN, 2, "grasp.kappa"),
    "planner step = inf": ({**hollow_dict(), "planner": {"step": float("inf")}}, PLAN, 2, "planner.step"),
    "replay hang = nan": ({**hollow_dict(), "replay": {"hang": float("nan")}}, PLAN, 2, "replay.hang"),
    "NaN finger": (with_("grasp", fingers=[[float("nan"), 0.057], [0.082, 0.057]]), PLAN, 2,
                   "grasp.fingers[0][0]: is not finite"),
    "infinite vertex": (polygon(POLY[:2] + [[float("inf"), 0.06]] + POLY[3:]), PLAN, 2,
                        "object.vertices[2][0]: is not finite"),
    # strict types and unknown keys
    "young as a string": (with_("material", young="5e7"), PLAN, 2, "material.young: Input should be a valid number"),
    "young as a boolean": (with_("material", young=True), PLAN, 2, "material.young"),
    "nodes as a string": (with_("object", nodes="120"), PLAN, 2, "object.nodes: Input should be a valid integer"),
    "nodes as a boolean": (with_("object", nodes=True), PLAN, 2, "object.nodes"),
    "nodes as a float": (with_("object", nodes=120.0), PLAN, 2, "object.nodes"),
    "seed as a string": ({**hollow_dict(), "seed": "1"}, PLAN, 2, "seed"),
    "misspelt key": (toml_with("young = 5e7", "yuong = 5e7"), PLAN, 2,
                     "unknown key material.yuong; did you mean young?"),
    "misspelt section": ({**hollow_dict(), "planer": {"max_iterations": 5}}, PLAN, 2,
                         "unknown key planer; did you mean planner?"),
    "unknown key, no near name": (with_("grasp", colour="red"), PLAN, 2, "unknown key grasp.colour"),
    # size limits, refused before any work
    "mesh too fine": (solid(max_area=1e-9), PLAN, 2, "object.max_area: the mesh would have about"),
    "solid with 100,000 boundary nodes": (solid(nodes=100_000), PLAN, 2, "[limits] triangles"),
    "ring with 10^9 nodes": (with_("object", nodes=10**9), PLAN, 2, "object.nodes: 1,000,000,000 nodes"),
    "10^6 replay states per segment": ({**hollow_dict(), "replay": {"states_per_segment": 10**6}}, PLAN, 2,
                                       "replay.states_per_segment"),
    "limits key misspelt": ({**hollow_dict(), "limits": {"triangle": 5}}, PLAN, 2, "did you mean triangles?"),
    # bad options
    "negative seed": (hollow_dict(), PLAN + " --seed -3", 2, "--seed"),
    "seed not a number": (hollow_dict(), PLAN + " --seed abc", 2, "--seed"),
    "magnify nan": (hollow_dict(), "show {sc} --out {out} --magnify nan", 2, "--magnify"),
    "magnify inf": (hollow_dict(), "show {sc} --out {out} --magnify inf", 2, "--magnify"),
    "magnify negative": (hollow_dict(), "show {sc} --out {out} --magnify -1", 2, "--magnify"),
    "unknown option": (hollow_dict(), PLAN + " --colour red", 2, "--colour"),
    "unknown command": (None, "paint {tmp}", 2, "paint"),
    "sweep stride 0": (hollow_dict(), "sweep {sc} --out {tmp}/new.sqlite --stride 0", 2, "--stride"),
    "sweep trials 0": (hollow_dict(), "sweep {sc} --out {tmp}/new.sqlite --trials 0", 2, "--trials"),
    "sweep workers 0": (hollow_dict(), "sweep {sc} --out {tmp}/new.sqlite --workers 0", 2, "--workers"),
    # unusable output locations
    "plan --out an existing file": (hollow_dict(), "plan {sc} --out {file} --no-figures", 2, "file.txt: --out"),
    "plan --out below a file": (hollow_dict(), "plan {sc} --out {file}/run --no-figures", 2, "file.txt"),
    "plan --out a folder of other files": (hollow_dict(), "plan {sc} --out {tmp}/docs --no-figures", 2,
                                           "docs/thesis.tex); give a new or empty folder, or --force"),
    "report --out a folder of other files": (None, "report {store} --out {tmp}/docs", 2, "no fingerlift run wrote"),
    "show --out an existing file": (hollow_dict(), "show {sc} --out {file}", 2, "file.txt: --out"),
    "sweep --out a folder": (hollow_dict(), "sweep {sc} --out {out}", 2, "is a folder"),
    "sweep --out below a file": (hollow_dict(), "sweep {sc} --out {file}/s.sqlite", 2, "file.txt"),
    "sweep --out a text file": (hollow_dict(), "sweep {sc} --out {file}", 2, "not an SQLite sweep store"),
    "report on a missing store": (None, "report {tmp}/none.sqlite --out {out}", 2, "none.sqlite: no such sweep store"),
    "report on a 0-byte store": (None, "report {store} --out {out}", 2, "empty.sqlite: empty file"),
    "report --out an existing file": (None, "report {store} --out {file}", 2, "file.txt: --out"),
    "report on a text file": (None, "report {file} --out {out}", 2, "not an SQLite sweep store"),
    "report on a folder": (None, "report {out} --out {tmp}/rep", 2, "no such sweep store"),
    # the smaller defects of issue 19
    "show magnify 1e308": (hollow_dict(), "show {sc} --out {out} --magnify 1e308", 2, "--magnify: must be a finite"),
    "certify box 0.5": (hollow_dict(), "certify {sc} --out {tmp}/cert --box 0.5", 2, "--box: must be > 1"),
    "certify max-seconds inf": (hollow_dict(), "certify {sc} --out {tmp}/cert --max-seconds inf", 2, "--max-seconds"),
    "sweep stride 1000": (hollow_dict(), "sweep {sc} --out {tmp}/new.sqlite --stride 1000", 2,
                          "--stride: must be less than the object's 48 boundary nodes"),
    "bow-tie outline": (polygon([[0.0, 0.0], [0.1, 0.1], [0.1, 0.0], [0.0, 0.1]]), PLAN, 2, "crosses itself"),
    "ring on a corner": (polygon([[0.0, -0.05], [0.05, 0.0], [0.0, 0.05], [-0.05, 0.0]]), PLAN, 2,
                         "a single corner it would balance on: turn the outline"),

}


@pytest.mark.parametrize("name", list(CASES))
def test_bad_input_or_output_exits_2_and_changes_nothing(name, tmp_path, capsys, monkeypatch):
    content, command, status, expected = CASES[name]
    monkeypatch.chdir(tmp_path)
    sc = tmp_path / "bad.toml"
    if content is not None:
        sc.write_bytes(content if isinstance(content, bytes) else
                       (content if isinstance(content, str) else to_toml(content)).encode())
    out = tmp_path / "out"
    out.mkdir()
    for k, v in EARLIER.items():
        (out / k).write_bytes(v)
    (tmp_path / "empty.sqlite").touch()
    (tmp_path / "file.txt").write_text("not a folder, not a store\n")
    (tmp_path / "docs").mkdir()
    (tmp_path / "docs" / "thesis.tex").write_text("precious\n")
    before = snapshot(tmp_path)
    argv = command.format(sc=sc, out=out, tmp=tmp_path, file=tmp_path / "file.txt",
                          store=tmp_path / "empty.sqlite").split()
    rc = main(argv)
    err = capsys.readouterr().err
    assert rc == status, err
    assert expected in err, err
    assert "Traceback" not in err
    usage = err.lstrip().startswith("Usage")
    assert len(err.strip().splitlines()) <= (5 if usage else 1), err
    assert snapshot(tmp_path) == before


def test_unwritable_output_folder(tmp_path, capsys):
    if os.geteuid() == 0:
        pytest.skip("root may write anywhere")
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    try:
        rc = main(["plan", str(EXAMPLES / "ellipse_hollow.toml"), "--out", str(ro / "run"), "--no-figures", "-q"])
        err = capsys.readouterr().err
        assert rc == 2 and "no permission to write" in err and str(ro) in err
        assert list(ro.iterdir()) == []
    finally:
        ro.chmod(0o755)


def test_version_and_debug(capsys):
    assert main(["--version"]) == 0
    assert capsys.readouterr().out.strip().startswith("fingerlift 0.")
    assert main(["plan", "/nonexistent/x.toml", "--out", "/nonexistent/o", "--debug"]) == 2
    err = capsys.readouterr().err
    assert "Traceback" in err and "x.toml: cannot read file" in err


def test_a_no_plan_run_leaves_only_its_own_files(tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    for k, v in EARLIER.items():
        (out / k).write_bytes(v)
    sc = tmp_path / "slippery.toml"
    sc.write_text((EXAMPLES / "ellipse_hollow.toml").read_text().replace("mu = 0.8", "mu = 0.05"))
    assert main(["plan", str(sc), "--out", str(out), "--no-figures", "-q"]) == 1
    assert sorted(p.name for p in out.iterdir()) == sorted([MARKER, "plan.json"])
    assert b'"feasible": false' in (out / "plan.json").read_bytes()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out", "slippery.toml"]  # no staging folder left


def _kill_when_staging(argv: list[str], parent: Path, pattern: str, timeout: float = 60.0) -> int:
    """Start ``fingerlift argv``, SIGKILL it once a staging folder matching ``pattern`` exists in ``parent``."""
    env = {**os.environ, "PYTHONPATH": str(ROOT / "src")}
    proc = subprocess.Popen([sys.executable, "-m", "fingerlift.cli", *argv], env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    t0 = time.monotonic()
    try:
        while not list(parent.glob(pattern)):
            assert proc.poll() is None, "the run ended before it could be killed"
            assert time.monotonic() - t0 < timeout
            time.sleep(0.02)
        time.sleep(0.3)
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    return proc.returncode


def test_kill_9_during_plan_leaves_the_earlier_folder_whole(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    for k, v in EARLIER.items():
        (out / k).write_bytes(v)
    before = snapshot(out)
    # figures make the run long enough to be killed while it works
    rc = _kill_when_staging(["plan", str(EXAMPLES / "ellipse_hollow.toml"), "--out", str(out), "-q"],
                            tmp_path, ".out.partial-*")
    assert rc == -signal.SIGKILL
    assert snapshot(out) == before
    # the next run removes the killed run's staging folder
    sc = tmp_path / "slippery.toml"
    sc.write_text((EXAMPLES / "ellipse_hollow.toml").read_text().replace("mu = 0.8", "mu = 0.05"))
    assert main(["plan", str(sc), "--out", str(out), "--no-figures", "-q"]) == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out", "slippery.toml"]


def test_a_raised_limit_admits_the_scenario():
    import fingerlift as fl

    d = solid(max_area=2e-6)
    with pytest.raises(fl.ScenarioError, match="limits"):
        fl.Scenario.from_dict({**d, "limits": {"triangles": 1000}})
    sc = fl.Scenario.from_dict({**d, "limits": {"triangles": 100_000}})
    est, actual = sc.estimated_triangles(), len(sc.build_object().triangles)
    assert 0.7 * actual <= est <= 1.5 * actual  # the estimate is a fair one


def test_more_workers_than_cores_warns(tmp_path, capsys, monkeypatch):
    import fingerlift.sweep as sweep_module

    monkeypatch.setattr(sweep_module, "run_sweep", lambda *a, **k: "swept")
    sc = tmp_path / "s.toml"
    sc.write_text(to_toml(hollow_dict()))
    assert main(["sweep", str(sc), "--out", str(tmp_path / "s.sqlite"), "--workers", "999", "-q"]) == 0
    err = capsys.readouterr().err
    assert "warning: --workers 999 is more than the" in err


@pytest.mark.parametrize("missing", [True, False])
def test_an_unreachable_scheduler_creates_nothing(tmp_path, capsys, monkeypatch, missing):
    import fingerlift.sweep.executors as executors
    import fingerlift.sweep.run as run_module

    if missing:
        monkeypatch.setitem(sys.modules, "distributed", None)  # makes `import distributed` fail
    else:
        pytest.importorskip("distributed")
        monkeypatch.setattr(run_module, "dask_client", lambda address: executors.dask_client(address, timeout="1s"))
    sc = tmp_path / "s.toml"
    sc.write_text(to_toml(hollow_dict()))
    store = tmp_path / "deep" / "s.sqlite"
    rc = main(["sweep", str(sc), "--out", str(store), "--scheduler", "tcp://127.0.0.1:9", "-q"])
    err = capsys.readouterr().err
    assert rc == 2 and "--scheduler" in err and "Traceback" not in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.toml"]


def test_kill_9_during_report_leaves_the_earlier_folder_whole(tmp_path):
    import fingerlift as fl
    from fingerlift.sweep import SweepOptions, run_sweep

    d = hollow_dict(object={"nodes": 24}, planner={"max_iterations": 30})
    store = tmp_path / "s.sqlite"
    run_sweep(fl.Scenario.from_dict(d), store, SweepOptions(stride=4, trials=1))
    out = tmp_path / "rep"
    out.mkdir()
    earlier = {"summary.md": b"an earlier report\n", "placements.png": b"\x89PNG earlier",
               MARKER: manifest("report", ["summary.md", "placements.png"])}
    for k, v in earlier.items():
        (out / k).write_bytes(v)
    before, store_bytes = snapshot(out), store.read_bytes()
    rc = _kill_when_staging(["report", str(store), "--out", str(out)], tmp_path, ".rep.partial-*")
    assert rc == -signal.SIGKILL
    assert snapshot(out) == before and store.read_bytes() == store_bytes


def test_sigterm_during_plan_is_an_interrupt_and_leaves_nothing_half_written(tmp_path):
    """SIGTERM is honoured like Ctrl-C: exit 130, "interrupted", the staging folder removed and the
    earlier run's folder byte-identical."""
    out = tmp_path / "out"
    out.mkdir()
    for k, v in EARLIER.items():
        (out / k).write_bytes(v)
    before = snapshot(out)
    env = {**os.environ, "PYTHONPATH": str(ROOT / "src")}
    proc = subprocess.Popen([sys.executable, "-m", "fingerlift.cli", "plan", str(EXAMPLES / "ellipse_hollow.toml"),
                             "--out", str(out), "-q"], env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            text=True)
    t0 = time.monotonic()
    while not list(tmp_path.glob(".out.partial-*")):
        assert proc.poll() is None, "the run ended before it could be terminated"
        assert time.monotonic() - t0 < 60
        time.sleep(0.02)
    time.sleep(0.3)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130 and "interrupted" in err and "Traceback" not in err
    assert snapshot(out) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]

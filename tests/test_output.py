"""Output folders (fingerlift.output): a run replaces only the files an earlier run's manifest
lists, refuses a folder with other files (exit 2) unless forced, never deletes its own input,
and leaves no staging folder behind."""

from __future__ import annotations

import json

import pytest

from fingerlift.cli import main
from fingerlift.errors import OutputError
from fingerlift.output import MARKER, RunFolder, read_manifest


def snapshot(root):
    return {str(p.relative_to(root)): (None if p.is_dir() else p.read_bytes()) for p in sorted(root.rglob("*"))}


def run_into(out, files: dict, **kw):
    with RunFolder(out, "test", **kw) as run:
        for name, data in files.items():
            (run.path / name).parent.mkdir(parents=True, exist_ok=True)
            (run.path / name).write_bytes(data)
        run.commit()
    return run


def test_a_run_writes_a_manifest_of_its_files_and_a_second_replaces_only_those(tmp_path):
    out = tmp_path / "out"
    run_into(out, {"plan.json": b"1", "img/a.png": b"a"})
    assert read_manifest(out) == {"plan.json", "img/a.png", MARKER}
    assert json.loads((out / MARKER).read_text())["command"] == "test"
    run_into(out, {"plan.json": b"2"})
    assert snapshot(out).keys() == {"plan.json", MARKER}  # the earlier run's image is gone
    assert (out / "plan.json").read_bytes() == b"2"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]  # no staging folder left


def test_a_folder_with_foreign_files_is_refused_and_left_untouched(tmp_path):
    out = tmp_path / "notes"
    out.mkdir()
    (out / "summary.md").write_text("x")  # a name fingerlift writes, but no manifest lists it
    (out / "thesis.tex").write_text("precious")
    before = snapshot(out)
    with pytest.raises(OutputError, match="no fingerlift run wrote"):
        RunFolder(out, "test")
    assert snapshot(out) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["notes"]


def test_force_writes_beside_foreign_files_and_keeps_them(tmp_path):
    out = tmp_path / "notes"
    out.mkdir()
    (out / "thesis.tex").write_text("precious")
    run_into(out, {"plan.json": b"1", "a.png": b"a"}, force=True)
    run_into(out, {"plan.json": b"2"}, force=True)
    assert (out / "thesis.tex").read_text() == "precious"
    assert sorted(p.name for p in out.iterdir()) == sorted([MARKER, "plan.json", "thesis.tex"])
    assert sorted(p.name for p in tmp_path.iterdir()) == ["notes"]


def test_an_earlier_manifest_does_not_vouch_for_files_it_does_not_list(tmp_path):
    out = tmp_path / "out"
    run_into(out, {"plan.json": b"1"})
    (out / "mine.txt").write_text("mine")
    with pytest.raises(OutputError, match="mine.txt"):
        RunFolder(out, "test")


def test_the_runs_own_input_inside_the_folder_is_kept(tmp_path):
    out = tmp_path / "run"
    run_into(out, {"plan.json": b"1", "a.png": b"a"})
    scenario = out / "my.toml"
    scenario.write_text("name = 'x'")
    run_into(out, {"plan.json": b"2"}, inputs=[scenario])
    assert scenario.read_text() == "name = 'x'"
    assert sorted(p.name for p in out.iterdir()) == sorted([MARKER, "plan.json", "my.toml"])


def test_an_input_that_is_a_file_of_the_earlier_run_is_refused(tmp_path):
    out = tmp_path / "run"
    run_into(out, {"plan.json": b"1"})
    with pytest.raises(OutputError, match="input"):
        RunFolder(out, "test", inputs=[out / "plan.json"])


def test_a_read_only_earlier_run_folder_is_refused(tmp_path):
    out = tmp_path / "out"
    run_into(out, {"plan.json": b"1"})
    before = snapshot(out)
    out.chmod(0o555)
    try:
        with pytest.raises(OutputError, match="permission"):
            RunFolder(out, "test")
        assert snapshot(out) == before
    finally:
        out.chmod(0o755)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]


def test_plan_refuses_a_folder_with_foreign_files_with_exit_2(tmp_path, capsys):
    from conftest import EXAMPLES

    notes = tmp_path / "notes"
    notes.mkdir()
    (notes / "summary.md").write_text("x\n")
    (notes / "thesis.tex").write_text("precious\n")
    before = snapshot(notes)
    rc = main(["plan", str(EXAMPLES / "ellipse_hollow.toml"), "--out", str(notes), "--no-figures", "-q"])
    err = capsys.readouterr().err
    assert rc == 2 and str(notes) in err and "--force" in err and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1
    assert snapshot(notes) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["notes"]


def test_a_full_disk_names_the_output_folder(tmp_path):
    """"No space left on device" from a writer that gives no file name is an OutputError naming
    the folder (exit 2), and the staging folder is removed."""
    import errno

    out = tmp_path / "out"
    with pytest.raises(OutputError, match=rf"{out}: --out: No space left on device while writing"):
        with RunFolder(out, "test"):
            raise OSError(errno.ENOSPC, "No space left on device")
    assert list(tmp_path.iterdir()) == []


def test_certify_writes_through_the_run_folder(tmp_path, capsys):
    """``fingerlift certify --out`` goes through the output machinery: a folder holding a foreign
    file is refused with exit 2 and left untouched; a second run replaces the first run's files;
    the scenario file inside the folder is never deleted."""
    from conftest import EXAMPLES

    notes = tmp_path / "notes"
    notes.mkdir()
    (notes / "summary.json").write_text("{}\n")
    (notes / "thesis.tex").write_text("precious\n")
    before = snapshot(notes)
    sc = str(EXAMPLES / "ellipse_hollow.toml")
    assert main(["certify", sc, "--out", str(notes)]) == 2
    assert snapshot(notes) == before
    out = tmp_path / "cert"
    out.mkdir()
    own = out / "my.toml"
    own.write_text((EXAMPLES / "ellipse_hollow.toml").read_text())
    for _ in range(2):
        assert main(["certify", str(own), "--out", str(out)]) == 0
        assert json.loads((out / "summary.json").read_text())["verdict"] == "reachable"
        assert read_manifest(out) >= {"summary.json"} and own.read_text()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cert", "notes"]

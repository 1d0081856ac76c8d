"""Output folders (fingerlift.output): a run replaces only the files an earlier run's manifest
lists, refuses a folder with other files (exit 2) unless forced, never deletes its own input,
and leaves no staging folder behind."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from conftest import EXAMPLES

from fingerlift.cli import main
from fingerlift.errors import OutputError
from fingerlift.output import MARKER, RunFolder, exchange, read_manifest, remove_stale_partials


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


def test_the_current_folder_is_refused_and_left_as_it_was(tmp_path, monkeypatch):
    """A run into the folder one is in (or one holding it) is refused: swapping it would pull the
    folder away from under the shell."""
    out = tmp_path / "out"
    run_into(out, {"plan.json": b"1"})
    before = snapshot(out)
    (out / "sub").mkdir()
    for where in (out, out / "sub"):
        monkeypatch.chdir(where)
        with pytest.raises(OutputError, match="current folder"):
            RunFolder(out, "test")
    (out / "sub").rmdir()
    assert snapshot(out) == before


def test_exchange_swaps_two_folders_or_says_it_could_not(tmp_path):
    """exchange swaps two folders' contents in one step (True); where the system refuses the swap
    (a folder with its own subfolder) it returns False and nothing changed."""
    a, b = tmp_path / "a", tmp_path / "b"
    a.mkdir(), b.mkdir()
    (a / "x").write_text("from a")
    (b / "y").write_text("from b")
    assert exchange(a, b) is True
    assert [p.name for p in a.iterdir()] == ["y"] and [p.name for p in b.iterdir()] == ["x"]
    (a / "inner").mkdir()
    before = snapshot(tmp_path)
    assert exchange(a, a / "inner") is False
    assert snapshot(tmp_path) == before


def test_a_staging_folder_of_a_live_process_is_kept_even_one_we_may_not_signal(tmp_path, monkeypatch):
    """Staging folders beside the output of processes that are gone are removed; those of a live
    process are kept, also where the process belongs to another user (signalling it is refused)."""
    import os

    out = tmp_path / "out"
    gone, other, mine = (tmp_path / f".out.partial-{pid}-x" for pid in (999_999_991, 999_999_992, os.getpid()))
    for p in (gone, other, mine):
        p.mkdir()
    real_kill = os.kill

    def kill(pid, sig):
        if pid == 999_999_992:
            raise PermissionError(1, "Operation not permitted")
        return real_kill(pid, sig)

    monkeypatch.setattr(os, "kill", kill)
    remove_stale_partials(out)
    assert not gone.exists() and other.exists() and mine.exists()


def test_after_a_stop_request_nothing_is_committed(tmp_path):
    """Once STOP is set (the CLI's SIGTERM handler), a run folder commits nothing, even where the
    KeyboardInterrupt the handler raised was caught by library code: the earlier run stays whole
    and the staging folder is removed."""
    from fingerlift.output import STOP

    out = tmp_path / "out"
    run_into(out, {"plan.json": b"earlier"})
    before = snapshot(out)
    try:
        with pytest.raises(KeyboardInterrupt):
            with RunFolder(out, "test") as run:
                (run.path / "plan.json").write_bytes(b"later")
                STOP.set()  # the signal arrived; its KeyboardInterrupt was swallowed somewhere
                run.commit()
    finally:
        STOP.clear()
    assert snapshot(out) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]


def test_exchange_takes_paths_relative_to_the_current_folder(tmp_path, monkeypatch):
    """Relative paths are the current folder's, as everywhere in Python."""
    monkeypatch.chdir(tmp_path)
    a, b = tmp_path / "a", tmp_path / "b"
    a.mkdir(), b.mkdir()
    (a / "x").write_text("from a")
    (b / "y").write_text("from b")
    assert exchange(Path("a"), Path("b")) is True
    assert [p.name for p in a.iterdir()] == ["y"] and [p.name for p in b.iterdir()] == ["x"]


@pytest.mark.parametrize("writer", ["plan_and_write", "show_scenario", "certify_and_write"])
def test_the_writers_refuse_foreign_files_unless_forced(tmp_path, writer):
    """The library's writers, called without ``force``, refuse a folder holding files no run wrote,
    before any work, and leave it as it was."""
    import fingerlift as fl
    import fingerlift.output as output

    out = tmp_path / "notes"
    out.mkdir()
    (out / "thesis.tex").write_text("precious")
    before = snapshot(tmp_path)
    sc = fl.load_scenario(EXAMPLES / "ellipse_hollow.toml")
    with pytest.raises(OutputError, match="no fingerlift run wrote"):
        getattr(output, writer)(sc, out)
    assert snapshot(tmp_path) == before


def test_plan_and_write_returns_the_plan_it_wrote(tmp_path):
    import fingerlift as fl
    from fingerlift.output import plan_and_write

    sc = fl.load_scenario(EXAMPLES / "ellipse_hollow.toml")
    result = plan_and_write(sc, tmp_path / "out", seed=1, figures=False)
    written = json.loads((tmp_path / "out" / "plan.json").read_text())
    assert result.feasible and written["feasible"] is True
    assert written["path"] == result.to_json()["path"]

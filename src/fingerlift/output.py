"""Writing results to an output folder: plan.json and figures, one run's files only.

Every run writes a manifest, :data:`MARKER` (JSON: the command and the files it wrote), into its
folder; only the files an earlier run listed there count as fingerlift's. :class:`RunFolder`
checks the location before any work (a file where a folder is wanted, no write permission, a
folder holding files that no earlier run's manifest lists: :class:`~fingerlift.errors.OutputError`,
unless ``force``), writes the run into a staging folder beside it and puts it in place at the
end. A folder holding only an earlier run's files is swapped for the new one with one atomic
rename, so a run that fails or is killed (even with SIGKILL) leaves the earlier result whole.
With other files present (the run's own input, or anything else under ``force``) only the
earlier manifest's files are replaced, one by one, and the manifest last; every other file is
left alone (under ``force``, a file with the name of one the run writes is replaced). The run's
own input files are never deleted, and no staging folder is left behind.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import errno
import json
import os
import shutil
import tempfile
import threading
from pathlib import Path

from .errors import OutputError

#: the manifest that marks a folder as a fingerlift run's: JSON {"command": ..., "files": [...]},
#: the files (relative paths) that run wrote
MARKER = ".fingerlift-run"


def _renameat2():
    """glibc's renameat2, or None where it does not exist."""
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or None, use_errno=True)
        fn = libc.renameat2
    except (OSError, AttributeError):
        return None
    fn.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_uint]
    return fn


_RENAMEAT2 = _renameat2()
_AT_FDCWD, _RENAME_EXCHANGE = -100, 2


def exchange(a: Path, b: Path) -> bool:
    """Swap two existing paths atomically (Linux ``renameat2(RENAME_EXCHANGE)``).

    Returns False where the system or the file system cannot do it (then nothing changed).
    """
    if _RENAMEAT2 is None:
        return False
    if _RENAMEAT2(_AT_FDCWD, os.fsencode(a), _AT_FDCWD, os.fsencode(b), _RENAME_EXCHANGE) == 0:
        return True
    err = ctypes.get_errno()
    if err in (errno.EINVAL, errno.ENOSYS, errno.ENOTSUP, errno.EOPNOTSUPP):
        return False
    raise OSError(err, os.strerror(err), str(a))


def read_manifest(path: Path) -> set[str] | None:
    """The files (relative paths, with the manifest itself) an earlier run listed in ``path``'s
    manifest, or None where there is no readable manifest."""
    try:
        data = json.loads((Path(path) / MARKER).read_text(encoding="utf-8"))
        files = {str(f) for f in data["files"]}
    except (OSError, ValueError, KeyError, TypeError):
        return None
    if any(Path(f).is_absolute() or ".." in Path(f).parts for f in files):
        return None
    return files | {MARKER}


def _files_under(path: Path) -> set[str]:
    """Every file (and symbolic link) under ``path``, as relative paths."""
    out = set()
    for root, dirs, files in os.walk(path):
        rel = Path(root).relative_to(path)
        out.update(str(rel / f) if str(rel) != "." else f for f in files)
        out.update(str(rel / d) if str(rel) != "." else d for d in dirs if (Path(root) / d).is_symlink())
    return out


def foreign_files(path: Path, inputs=()) -> list[str]:
    """The files in ``path`` that no earlier fingerlift run's manifest lists (sorted), leaving out
    the run's own ``inputs`` (paths) that lie inside it."""
    listed = read_manifest(path) or set()
    return sorted(_files_under(path) - listed - _inside(path, inputs))


def _inside(path: Path, inputs) -> set[str]:
    out = set()
    base = Path(path).resolve()
    for f in inputs:
        try:
            out.add(str(Path(f).resolve().relative_to(base)))
        except ValueError:
            continue
    return out


def check_out_dir(out: Path, option: str = "--out", force: bool = False, inputs=()) -> Path:
    """Check that ``out`` can receive a run's folder; return its absolute path.

    ``inputs`` are the files the run reads: they may lie inside ``out`` (they are kept), but not
    be files of the earlier run there (the run would replace what it reads).

    Raises
    ------
    OutputError
        ``out`` is a file, a folder holding files no earlier fingerlift run wrote (unless
        ``force``), the current folder (or holds it), a folder without write permission, or
        lies where no folder can be written.
    """
    out = Path(out).expanduser().absolute()
    if out.is_symlink():
        out = out.resolve()
    if out.exists() and not out.is_dir():
        raise OutputError("exists and is not a folder", key=option, source=str(out))
    if out.is_dir():
        try:
            foreign = foreign_files(out, inputs)
        except OSError as exc:
            raise OutputError(f"cannot list the folder ({exc.strerror})", key=option, source=str(out)) from None
        if foreign and not force:
            raise OutputError(f"the folder holds {len(foreign)} file(s) that no fingerlift run wrote (such as "
                              f"{out / foreign[0]}); give a new or empty folder, or --force to write beside them",
                              key=option, source=str(out))
        listed = read_manifest(out) or set()
        for f in sorted(_inside(out, inputs) & listed):
            raise OutputError(f"holds this run's input {out / f}, a file of the earlier run that would be replaced",
                              key=option, source=str(out))
        cwd = Path.cwd().absolute()
        if cwd == out or out in cwd.parents:
            raise OutputError("is the current folder (or holds it); give another folder", key=option, source=str(out))
        # (the owner's write bit too: a folder made read-only is refused even where root could write)
        if not os.access(out, os.W_OK | os.X_OK) or not out.stat().st_mode & 0o200:
            raise OutputError("no permission to write in the folder (it is read-only)", key=option, source=str(out))
    parent = out.parent
    while not parent.exists():
        parent = parent.parent
    if not parent.is_dir():
        raise OutputError(f"{parent} is not a folder", key=option, source=str(out))
    if not os.access(parent, os.W_OK | os.X_OK):
        raise OutputError(f"no permission to write in {parent}", key=option, source=str(out))
    return out


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def remove_stale_partials(out: Path) -> None:
    """Remove the staging folders beside ``out`` left by runs that were killed (their process is gone)."""
    for p in out.parent.glob(f".{out.name}.partial-*-*"):
        try:
            pid = int(p.name[len(f".{out.name}.partial-"):].split("-")[0])
        except ValueError:
            continue
        if pid != os.getpid() and not _alive(pid):
            shutil.rmtree(p, ignore_errors=True)


#: Set when the user asked the process to stop (the CLI's SIGTERM and Ctrl-C handlers): no run
#: folder commits after it, even where a library caught the KeyboardInterrupt the handler raised
#: (an interrupt during numba's first compilation was seen to be lost).
STOP = threading.Event()


class RunFolder:
    """A run's output folder, staged beside ``out`` and swapped in by :meth:`commit`.

    The location is checked on construction (:func:`check_out_dir`), before any work.
    Write the files into :attr:`path`; :meth:`commit` makes them ``out``'s whole content.
    Used as a context manager, a run that ends without :meth:`commit` removes its staging
    folder and leaves ``out`` as it was.

    Parameters
    ----------
    out : path
        The output folder (created if missing).
    command : str
        The command writing it (recorded in the marker file).
    option : str
        The option that named ``out``, for messages.
    force : bool
        Write into a folder that holds files no fingerlift run wrote (they are kept).
    inputs : sequence of paths
        The files the run reads (kept where they lie inside ``out``).
    """

    def __init__(self, out, command: str, option: str = "--out", force: bool = False, inputs=()):
        self.out = check_out_dir(out, option, force, inputs)
        self.command = command
        self.option = option
        self.force = force
        self.inputs = tuple(inputs)
        try:
            self.out.parent.mkdir(parents=True, exist_ok=True)
            remove_stale_partials(self.out)
            self.path = Path(tempfile.mkdtemp(prefix=f".{self.out.name}.partial-{os.getpid()}-", dir=self.out.parent))
        except OSError as exc:
            raise OutputError(f"cannot create a folder beside it ({exc.strerror})", key=option, source=str(self.out)) from None
        self.committed = False

    def __enter__(self) -> "RunFolder":
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if not self.committed:
            shutil.rmtree(self.path, ignore_errors=True)
        if isinstance(exc, OSError) and not exc.filename and exc.errno in (errno.ENOSPC, errno.EDQUOT, errno.EROFS, errno.EIO):
            # a write failed without a file name (a full disk, e.g. in a figure writer): name the folder
            raise OutputError(f"{exc.strerror or exc} while writing the results; nothing was changed",
                              key=self.option, source=str(self.out)) from exc

    def final(self, path: Path) -> Path:
        """Where a file written in the staging folder ends up after :meth:`commit`."""
        return self.out / Path(path).relative_to(self.path)

    def commit(self) -> Path:
        """Put the staged files in place of the earlier run's (module docstring) and remove the
        staging folder. After a stop request (:data:`STOP`) nothing is put in place: the
        interrupt is raised again, whatever code between the signal and here did with it."""
        if STOP.is_set():
            raise KeyboardInterrupt
        files = sorted(_files_under(self.path))
        (self.path / MARKER).write_text(json.dumps({"command": self.command, "files": files}, indent=1) + "\n",
                                        encoding="utf-8")
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(self.path, 0o777 & ~umask)  # mkdtemp makes it private; give it a normal folder's mode
        try:
            if not self.out.exists():
                os.rename(self.path, self.out)
            elif not foreign_files(self.out) and not _inside(self.out, self.inputs) and exchange(self.path, self.out):
                shutil.rmtree(self.path)  # now the earlier run's files, and only those
            else:
                self._replace_files(files)
        finally:
            if self.path.exists():
                shutil.rmtree(self.path, ignore_errors=True)
        self.committed = True
        return self.out

    def _replace_files(self, files: list[str]) -> None:
        """Replace the earlier manifest's files by the staged ones, file by file, the manifest last."""
        earlier = (read_manifest(self.out) or {MARKER}) - {MARKER}
        keep = _inside(self.out, self.inputs)
        for f in sorted(earlier - set(files) - keep):
            target = self.out / f
            if target.is_file() or target.is_symlink():
                target.unlink()
        for f in files + [MARKER]:
            target = self.out / f
            target.parent.mkdir(parents=True, exist_ok=True)
            os.replace(self.path / f, target)


def dumps(data: dict) -> str:
    """The canonical text of a result: indented, key-sorted JSON."""
    return json.dumps(data, indent=1, sort_keys=True, allow_nan=False) + "\n"


def write_text(path: Path, text: str) -> Path:
    """Write ``text`` to ``path`` atomically (temp file in the same directory, then rename): a killed
    run never leaves half a file."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes it private; give it a normal file's mode
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def write_json(path: Path, data: dict) -> Path:
    """Write ``data`` to ``path`` atomically as :func:`dumps` gives it (:func:`write_text`)."""
    return write_text(path, dumps(data))


def write_certificate(certificate, path: Path) -> Path:
    """Write a :class:`~fingerlift.hollow.certify.Certificate` as compact JSON (its floats exact
    binary64 values) to ``path`` atomically."""
    return write_text(path, json.dumps(certificate.to_json(), separators=(",", ":"), allow_nan=False) + "\n")


def write_outcome(verdict, out_dir) -> list[Path]:
    """Write a certifier's :class:`~fingerlift.hollow.certify.Verdict` to ``out_dir/summary.json``
    and, with a proof, its certificate to ``out_dir/certificate.json``; for ``reachable`` the witness
    is in the summary. Returns the files written."""
    out_dir = Path(out_dir)
    summary = verdict.summary()
    summary["found_by"] = verdict.found_by
    summary["witness"] = None if verdict.path is None else [[float(v) for v in p] for p in verdict.path]
    files = []
    if verdict.certificate is not None:
        files.append(write_certificate(verdict.certificate, out_dir / "certificate.json"))
    else:
        (out_dir / "certificate.json").unlink(missing_ok=True)  # never leave an earlier run's proof beside this verdict
    files.append(write_json(out_dir / "summary.json", summary))
    return files


def plan_and_write(scenario, out_dir: Path, seed=None, figures: bool = True, progress=None, force: bool = False,
                   inputs=()):
    """Plan ``scenario``, write ``out_dir/plan.json`` and (optionally) the figures and ``index.html``.

    ``out_dir`` is checked before any work and receives this run's files only
    (:class:`RunFolder`; ``force`` and ``inputs`` as there). Returns the plan result (a :class:`~fingerlift.plan.HollowPlan` or a
    solid plan).
    """
    from .plan import plan

    with RunFolder(out_dir, "plan", force=force, inputs=inputs) as run:
        result = plan(scenario, seed=seed, progress=progress)
        data = result.to_json()
        data["scenario_input"] = scenario.to_dict()  # the whole scenario, so the run can be exported (engines/)
        write_json(run.path / "plan.json", data)
        if figures:
            if progress:
                progress("drawing figures")
            from .plan import figures as write_figures
            from .viz.viewer import write_plan_viewer

            write_figures(result, run.path)
            write_plan_viewer(result, run.path)  # index.html: the plan in a browser, offline
        run.commit()
    return result


def certify_and_write(scenario, out_dir: Path, options=None, force: bool = False, inputs=()):
    """Certify the scenario's placement with its kind's certifier (:data:`fingerlift.plan.KINDS`) and
    write :func:`write_outcome`'s files into ``out_dir``, which receives this run's files only
    (:class:`RunFolder`; ``force`` and ``inputs`` as there). ``options`` is a
    :class:`~fingerlift.hollow.certify.CertifyOptions`. Returns (verdict, the files at their final place).
    """
    from .plan import KINDS

    with RunFolder(out_dir, "certify", force=force, inputs=inputs) as run:
        verdict, _, _ = KINDS[scenario.kind].certify_scenario(scenario, options)
        files = write_outcome(verdict, run.path)
        run.commit()
    return verdict, [run.final(f) for f in files]


def show_scenario(scenario, out_dir: Path, magnify: float = 1.0, force: bool = False, inputs=(),
                  patch: bool = False) -> list[Path]:
    """Figure of the reference and resting shapes and a JSON summary of the resting state.

    Returns the files written, at their final place in ``out_dir`` (:class:`RunFolder`; ``force``
    and ``inputs`` as there).
    """
    from .plan import show

    with RunFolder(out_dir, "show", force=force, inputs=inputs) as run:
        figure, summary = show(scenario, run.path, magnify, **({"patch": True} if patch else {}))
        extra = [run.path / name for name in summary.get("figures", ())]  # beside the main figure
        files = [figure, *extra, write_json(run.path / "summary.json", summary)]
        run.commit()
    return [run.final(f) for f in files]

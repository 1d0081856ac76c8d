"""Writing results to an output folder: plan.json and figures, one run's files only.

An output folder holds the files of exactly one run. :class:`RunFolder` checks the location
before any work (a file where a folder is wanted, no write permission, a folder that holds
something other than fingerlift results: :class:`~fingerlift.errors.OutputError`), writes the
run into a temporary folder beside it and swaps that in at the end with one atomic rename. A
run that fails or is killed (even with SIGKILL) leaves the earlier result whole; a finished run
leaves nothing of an earlier one.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import errno
import json
import os
import shutil
import tempfile
from pathlib import Path

from .errors import OutputError

#: the file that marks a folder as a fingerlift run's (its content: the command that wrote it)
MARKER = ".fingerlift-run"
#: files whose presence marks a folder written before the marker existed
LEGACY_MARKERS = ("plan.json", "summary.json", "summary.md")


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


def is_run_folder(path: Path) -> bool:
    """An empty folder, or one a fingerlift command wrote."""
    names = {p.name for p in path.iterdir()}
    return not names or MARKER in names or bool(names & set(LEGACY_MARKERS))


def check_out_dir(out: Path, option: str = "--out") -> Path:
    """Check that ``out`` can receive a run's folder; return its absolute path.

    Raises
    ------
    OutputError
        ``out`` is a file, a folder holding something other than a fingerlift result, the
        current folder (or holds it), or lies where no folder can be written.
    """
    out = Path(out).expanduser().absolute()
    if out.is_symlink():
        out = out.resolve()
    if out.exists() and not out.is_dir():
        raise OutputError("exists and is not a folder", key=option, source=str(out))
    if out.is_dir():
        try:
            ours = is_run_folder(out)
        except OSError as exc:
            raise OutputError(f"cannot list the folder ({exc.strerror})", key=option, source=str(out)) from None
        if not ours:
            raise OutputError("the folder holds files that are not a fingerlift result; give a new or empty folder",
                              key=option, source=str(out))
        cwd = Path.cwd().absolute()
        if cwd == out or out in cwd.parents:
            raise OutputError("is the current folder (or holds it); give another folder", key=option, source=str(out))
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
    """

    def __init__(self, out, command: str, option: str = "--out"):
        self.out = check_out_dir(out, option)
        self.command = command
        try:
            self.out.parent.mkdir(parents=True, exist_ok=True)
            remove_stale_partials(self.out)
            self.path = Path(tempfile.mkdtemp(prefix=f".{self.out.name}.partial-{os.getpid()}-", dir=self.out.parent))
        except OSError as exc:
            raise OutputError(f"cannot create a folder beside it ({exc.strerror})", key=option, source=str(self.out)) from None
        self.committed = False

    def __enter__(self) -> "RunFolder":
        return self

    def __exit__(self, *exc) -> None:
        if not self.committed:
            shutil.rmtree(self.path, ignore_errors=True)

    def final(self, path: Path) -> Path:
        """Where a file written in the staging folder ends up after :meth:`commit`."""
        return self.out / Path(path).relative_to(self.path)

    def commit(self) -> Path:
        """Swap the staged folder in for ``out`` (atomically) and remove the earlier content."""
        (self.path / MARKER).write_text(self.command + "\n", encoding="utf-8")
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(self.path, 0o777 & ~umask)  # mkdtemp makes it private; give it a normal folder's mode
        if not self.out.exists():
            os.rename(self.path, self.out)
        elif exchange(self.path, self.out):
            shutil.rmtree(self.path, ignore_errors=True)  # now the earlier run's files
        else:  # no atomic exchange here: the earlier folder is set aside first, then removed
            old = Path(tempfile.mkdtemp(prefix=f".{self.out.name}.old-", dir=self.out.parent))
            os.rename(self.out, old / "run")
            os.rename(self.path, self.out)
            shutil.rmtree(old, ignore_errors=True)
        self.committed = True
        return self.out


def dumps(data: dict) -> str:
    """The canonical text of a result: indented, key-sorted JSON."""
    return json.dumps(data, indent=1, sort_keys=True, allow_nan=False) + "\n"


def write_json(path: Path, data: dict) -> Path:
    """Write ``data`` to ``path`` atomically (temp file in the same directory, then rename)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(dumps(data))
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes it private; give it a normal file's mode
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def plan_and_write(scenario, out_dir: Path, seed=None, figures: bool = True, progress=None):
    """Plan ``scenario``, write ``out_dir/plan.json`` and (optionally) the figures.

    ``out_dir`` is checked before any work and receives this run's files only
    (:class:`RunFolder`). Returns the plan result (a :class:`~fingerlift.plan.HollowPlan` or a
    solid plan).
    """
    from .plan import plan

    with RunFolder(out_dir, "plan") as run:
        result = plan(scenario, seed=seed, progress=progress)
        data = result.to_json()
        data["scenario_input"] = scenario.to_dict()  # the whole scenario, so the run can be exported (engines/)
        write_json(run.path / "plan.json", data)
        if figures:
            if progress:
                progress("drawing figures")
            from .plan import figures as write_figures

            write_figures(result, run.path)
        run.commit()
    return result


def show_scenario(scenario, out_dir: Path, magnify: float = 1.0) -> list[Path]:
    """Figure of the reference and resting shapes and a JSON summary of the resting state.

    Returns the files written, at their final place in ``out_dir`` (:class:`RunFolder`).
    """
    from .plan import show

    with RunFolder(out_dir, "show") as run:
        figure, summary = show(scenario, run.path, magnify)
        files = [figure, write_json(run.path / "summary.json", summary)]
        run.commit()
    return [run.final(f) for f in files]

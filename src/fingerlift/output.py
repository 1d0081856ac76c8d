"""Writing results to an output directory: plan.json (atomically) and figures.

Input is validated before anything is written, so a bad scenario never touches earlier
results; JSON files are replaced atomically, so a killed run never leaves half a file.
"""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path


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

    Returns the plan result (a :class:`~fingerlift.plan.HollowPlan` or a solid plan).
    """
    from .plan import plan

    result = plan(scenario, seed=seed, progress=progress)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    write_json(out_dir / "plan.json", result.to_json())
    if figures:
        if progress:
            progress("drawing figures")
        from .plan import figures as write_figures

        write_figures(result, out_dir)
    return result


def show_scenario(scenario, out_dir: Path, magnify: float = 1.0) -> list[Path]:
    """Figure of the reference and resting shapes and a JSON summary of the resting state."""
    from .plan import show

    out_dir = Path(out_dir)
    figure, summary = show(scenario, out_dir, magnify)
    return [figure, write_json(out_dir / "summary.json", summary)]

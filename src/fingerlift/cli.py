"""The ``fingerlift`` command line: a thin layer over the library.

Exit status, for every command: 0 success; 1 only "valid input, no plan" (plan.json says
why); 2 every bad input or unusable output location, with one line naming the file, key or
option, no traceback (``--debug`` shows one), nothing in the output folder changed; 3 an
internal error (a bug: please report it with the ``--debug`` traceback); 130 interrupted.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import signal
import sys
import threading
import traceback
from pathlib import Path
from typing import Optional

import typer

from .constants import VERSION
from .errors import InputError, ScenarioError

#: largest ``show --magnify``: the drawn displacements stay finite (1e308 overflowed to inf)
MAX_MAGNIFY = 1e6
#: exit statuses of the command line
EXIT_OK, EXIT_NO_PLAN, EXIT_BAD_INPUT, EXIT_INTERNAL, EXIT_INTERRUPTED = 0, 1, 2, 3, 130

# rich_markup_mode=None: help texts are plain text ("[planner] max_iterations" is a key, not markup),
# and flags show no "<bool>" metavar
app = typer.Typer(add_completion=False, no_args_is_help=True, pretty_exceptions_enable=False, rich_markup_mode=None,
                  help="Plan two-finger movements that lift a deformable 2D object off a table.")


def _version(value: bool) -> None:
    if value:
        typer.echo(f"fingerlift {VERSION}")
        raise typer.Exit()


@app.callback()
def _root(version: bool = typer.Option(False, "--version", callback=_version, is_eager=True,
                                       help="print the version and exit"),
          debug: bool = typer.Option(False, "--debug", help="on an error, show the traceback (any position)")):
    """Plan two-finger movements that lift a deformable 2D object off a table."""


def _say(quiet: bool):
    def say(msg: str) -> None:
        if not quiet:
            typer.echo(f"fingerlift: {msg}", err=True)
    return say


@app.command()
def show(scenario: Path = typer.Argument(..., metavar="SCENARIO", help="scenario TOML file"),
         out: Path = typer.Option(..., "--out", help="output directory"),
         magnify: float = typer.Option(1.0, help="magnification of the drawn displacements"),
         force: bool = typer.Option(False, "--force", help="write into a folder that holds files no fingerlift run wrote "
                                           "(they are kept; a file with the name of one this run writes is replaced)"),
         patch: bool = typer.Option(False, "--patch", help="3-D objects: also press the fingertips in and draw finger "
                                           "1's patch (patch.png: sticking and slipping points, the force and its cone)")):
    """Draw the object at rest under gravity and write a JSON summary."""
    from .output import show_scenario
    from .plan import KINDS
    from .scenario import load_scenario

    sc = load_scenario(scenario)
    if not (math.isfinite(magnify) and 0 < magnify <= MAX_MAGNIFY):
        raise ScenarioError(f"must be a finite number > 0 and at most {MAX_MAGNIFY:g} (got {magnify!r})", key="--magnify")
    _rest_warning(sc)
    if patch and "patch" not in KINDS[sc.kind].show_options:
        raise ScenarioError(f"not drawn for kind = {sc.kind!r} (3-D objects only)", key="--patch")
    files = show_scenario(sc, out, magnify=magnify, force=force, inputs=[scenario], patch=patch)
    for f in files:
        typer.echo(str(f))
    summary = Path(out) / "summary.json"
    warning = json.loads(summary.read_text()).get("warning") if summary.exists() else None
    if warning:  # the resting ring is unstable or crosses itself under exact mechanics
        typer.echo(warning, err=True)


def _rest_warning(sc) -> None:
    """Warn (one line each) when a ring's linear resting state lies far outside the linear range,
    and for a planner key that the backend ignores."""
    for line in (sc.rest_warning(), sc.planner_warning()):
        if line:
            typer.echo(f"fingerlift: {line}", err=True)


def _solid_is_linear(sc) -> None:
    """Say so when ``[mechanics] model = "nonlinear"`` is set on a solid: it is planned linear."""
    from .plan import KINDS

    note = KINDS[sc.kind].linear_note
    if note is not None and sc.spec.mechanics.model == "nonlinear":
        typer.echo(f"fingerlift: warning: {note}", err=True)


@app.command()
def plan(scenario: Path = typer.Argument(..., metavar="SCENARIO", help="scenario TOML file"),
         out: Path = typer.Option(..., "--out", help="output directory for plan.json and figures"),
         seed: Optional[int] = typer.Option(None, help="override the scenario's seed"),
         figures: bool = typer.Option(True, "--figures/--no-figures", help="draw the figures"),
         quiet: bool = typer.Option(False, "--quiet", "-q", help="no progress messages"),
         force: bool = typer.Option(False, "--force", help="write into a folder that holds files no fingerlift run wrote "
                                           "(they are kept; a file with the name of one this run writes is replaced)")):
    """Plan, replay, and write DIR/plan.json and the figures."""
    from .scenario import load_scenario
    from .output import plan_and_write
    from .plan import KINDS
    from .planning.trust import trust_warning

    sc = load_scenario(scenario)
    if seed is not None and seed < 0:
        raise ScenarioError("must be >= 0", key="--seed")
    _solid_is_linear(sc)
    _rest_warning(sc)
    result = plan_and_write(sc, out, seed=seed, figures=figures, progress=_say(quiet), force=force, inputs=[scenario])
    data = result.to_json()
    if data["feasible"]:
        typer.echo(f"plan found: goal work {data['work']:.4g} J, {len(data['path']) - 2} turn(s); "
                   f"straight squeeze {'succeeds' if data['straight']['feasible'] else 'fails'}; wrote {out / 'plan.json'}")
    else:
        typer.echo(f"no plan: {data['reason']}; wrote {out / 'plan.json'}")
    nonlinear = data.get("nonlinear") or {}
    # one line: what fails under exact mechanics (solids are planned linear: no advice to plan them exactly)
    warning = nonlinear.get("warning") or trust_warning(nonlinear, exact_planning=KINDS[sc.kind].exact_planning)
    if warning and (data["feasible"] or not nonlinear.get("rest_stable", True)):
        typer.echo(warning, err=True)
    if not data["feasible"]:
        raise typer.Exit(1)


@app.command()
def sweep(scenario: Path = typer.Argument(..., metavar="SCENARIO", help="scenario TOML file"),
          out: Path = typer.Option(..., "--out", help="SQLite store (created or resumed)"),
          stride: int = typer.Option(1, help="every K-th node is a candidate finger node"),
          trials: int = typer.Option(5, help="planning attempts per placement"),
          points: Optional[int] = typer.Option(
              None, help="3-D objects: candidate fingertip points on the surface, well spread (default 24)"),
          angle: Optional[float] = typer.Option(
              None, help="3-D objects: pair two points when their line is within this many degrees of both inward "
              "normals (default 40)"),
          pairs: Optional[str] = typer.Option(
              None, help="3-D objects: mirror-x or mirror-z sweeps the pairs of points across the symmetry plane x = 0 "
              "or z = 0 (--points pairs) instead of the pairs --angle chooses"),
          workers: int = typer.Option(1, help="local worker processes"),
          scheduler: Optional[str] = typer.Option(None, help="Dask distributed scheduler address"),
          max_iterations: Optional[int] = typer.Option(
              None, help="planner budget per trial, overriding [planner] max_iterations (part of the store's identity)"),
          mechanics: Optional[str] = typer.Option(
              None, help="linear or nonlinear: overrides [mechanics] model (default: the scenario's own)"),
          exact_check: bool = typer.Option(
              False, "--exact-check", help="hollow, linear: also check each planned placement's plan under exact "
              "mechanics (verdicts.exact_ok; about 0.24 s a placement)"),
          quiet: bool = typer.Option(False, "--quiet", "-q", help="no progress bar")):
    """Plan every finger placement (resumable); results go to an SQLite store."""
    from .scenario import load_scenario
    from .sweep import SweepOptions, run_sweep

    sc = load_scenario(scenario)
    for key, value in (("--stride", stride), ("--trials", trials), ("--workers", workers),
                       ("--max-iterations", 1 if max_iterations is None else max_iterations)):
        if value < 1:
            raise ScenarioError("must be >= 1", key=key)
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    if scheduler is None and workers > cores:
        typer.echo(f"fingerlift: warning: --workers {workers} is more than the {cores} core(s) available; "
                   "the extra processes only add memory and switching", err=True)
    if mechanics is not None and mechanics not in ("linear", "nonlinear"):
        raise ScenarioError(f"must be 'linear' or 'nonlinear', not {mechanics!r}", key="--mechanics")
    outline = getattr(sc, "outline", None)  # 2-D objects' candidate nodes (a 3-D sweep is refused by kind)
    if outline is not None and stride >= len(outline):  # one candidate node at most: no placement to sweep
        raise ScenarioError(f"must be less than the object's {len(outline)} boundary nodes (every K-th node is a "
                            f"candidate; {stride} leaves no pair of fingers)", key="--stride")
    if max_iterations is not None:
        sc = sc.replace(planner={"max_iterations": max_iterations})
    if mechanics is not None:
        sc = sc.replace(mechanics={"model": mechanics})
    _solid_is_linear(sc)
    _rest_warning(sc)
    summary = run_sweep(sc, out, SweepOptions(stride=stride, trials=trials, points=points, angle=angle, pairs=pairs), workers=workers,
                        scheduler=scheduler, progress=not quiet, exact_check=exact_check)
    typer.echo(summary)


@app.command()
def report(store: Path = typer.Argument(..., metavar="STORE", help="SQLite store written by `fingerlift sweep`"),
           out: Path = typer.Option(..., "--out", help="output directory"),
           csv: bool = typer.Option(True, "--csv/--no-csv", help="also export the rows as CSV"),
           compare: Optional[Path] = typer.Option(
               None, "--compare", help="a second store of the same object and stride (the other mechanics): "
               "also write compare.png and compare.md"),
           force: bool = typer.Option(False, "--force", help="write into a folder that holds files no fingerlift run wrote "
                                           "(they are kept; a file with the name of one this run writes is replaced)")):
    """Maps, statistics and a Markdown summary of a sweep."""
    from .sweep.report import write_report

    warn = lambda msg: typer.echo(f"fingerlift: warning: {msg}", err=True)  # noqa: E731
    for f in write_report(store, out, csv=csv, warn=warn, compare=compare, force=force):
        typer.echo(str(f))


@app.command()
def certify(scenario: Path = typer.Argument(..., metavar="SCENARIO", help="scenario TOML file"),
            out: Path = typer.Option(..., "--out", help="output directory for certificate.json and summary.json"),
            box: float = typer.Option(3.0, help="half-width of the first box, in |q_goal| (it grows where needed)"),
            max_cells: int = typer.Option(200_000, "--max-cells", help="budget: cells"),
            max_seconds: float = typer.Option(20.0, "--max-seconds", help="budget: seconds"),
            force: bool = typer.Option(False, "--force", help="write into a folder that holds files no fingerlift run wrote "
                                       "(they are kept; a file with the name of one this run writes is replaced)")):
    """Decide whether the placement's goal is reachable; write the certificate (exit 0 decided, 1 unknown)."""
    from .hollow.certify import CertifyOptions
    from .output import certify_and_write
    from .scenario import load_scenario

    sc = load_scenario(scenario)
    for key, value in (("--box", box), ("--max-cells", max_cells), ("--max-seconds", max_seconds)):
        if not (value > 0 and math.isfinite(value)):
            raise ScenarioError(f"must be a finite number > 0 (got {value!r})", key=key)
    if not box > 1:  # the goal lies at 1 (the unit is |q_goal|): a smaller box cannot hold it
        raise ScenarioError(f"must be > 1: the box's half-width is in units of |q_goal|, so a box of {box!r} "
                            "does not contain the goal", key="--box")
    _rest_warning(sc)
    options = CertifyOptions(box=box, max_cells=max_cells, max_seconds=max_seconds)
    verdict, files = certify_and_write(sc, out, options, force=force, inputs=[scenario])
    typer.echo(f"{verdict.verdict}: {verdict.reason}; wrote {', '.join(str(f) for f in files)}")
    if verdict.verdict == "unknown":
        raise typer.Exit(EXIT_NO_PLAN)


@app.command("check-certificate")
def check_certificate(file: Path = typer.Argument(..., metavar="FILE", help="certificate.json, or a sweep store (.sqlite)"),
                      sample: int = typer.Option(None, "--sample", help="store: re-check this many proven verdicts")):
    """Re-check a certificate, or a sweep store's proven verdicts (exit 0 valid, 1 invalid, 2 bad input)."""
    from .certcheck import check_file

    is_store = False
    with contextlib.suppress(OSError), file.open("rb") as fh:
        is_store = fh.read(16) == b"SQLite format 3\x00"
    if file.is_file() and is_store:
        from .sweep.certificates import check_store

        if sample is not None and sample < 1:
            raise ScenarioError(f"must be an integer >= 1 (got {sample})", key="--sample")
        rc, lines = check_store(file, sample)
        for line in lines:
            typer.echo(line)
        raise typer.Exit(rc)
    rc, message = check_file(file)
    typer.echo(message, err=rc == 2)
    raise typer.Exit(rc)


def _interrupted(exc: BaseException) -> bool:
    """Whether ``exc`` was raised while handling an interrupt (Ctrl-C or SIGTERM): an error in a
    library's clean-up then hides the KeyboardInterrupt, which stays in its context chain."""
    seen = set()
    while exc is not None and id(exc) not in seen:
        if isinstance(exc, KeyboardInterrupt):
            return True
        seen.add(id(exc))
        exc = exc.__context__ or exc.__cause__
    return False


# -- physics engines: export a plan and replay it in MuJoCo or Drake (fingerlift.engines) ---------
def _timing(speed: float, hold: float, extra_lift: float):
    from .engines.timeline import Timing

    for key, value in (("--speed", speed), ("--hold", hold), ("--extra-lift", extra_lift)):
        if not (math.isfinite(value) and (value > 0 or (key != "--speed" and value == 0))):
            raise ScenarioError(f"must be a finite number > 0 (got {value!r})", key=key)
    return Timing(speed=speed, hold=hold, extra_lift=extra_lift)


@app.command()
def export(plan_dir: Path = typer.Argument(..., help="folder written by `fingerlift plan` (its plan.json)"),
           to: str = typer.Option(..., "--to", help="mujoco or drake"),
           out: Optional[Path] = typer.Option(None, "--out", help="output folder (default PLAN_DIR/<engine>-export)"),
           motion: str = typer.Option("path", help="path (the planned path) or straight (the straight squeeze)"),
           speed: float = typer.Option(0.005, help="speed along the motion in the plan's coordinates (m/s)"),
           hold: float = typer.Option(1.0, help="hold at the end (s)"),
           extra_lift: float = typer.Option(0.005, "--extra-lift", help="rise of both fingertips after the goal (m)"),
           scenario: Optional[Path] = typer.Option(None, "--scenario", help="the scenario TOML, for a plan.json "
                                                   "without scenario_input")):
    """Write the plan's scene (object, table, fingertips, trajectory) in an engine's format."""
    from .engines.run import export_plan

    files = export_plan(plan_dir, to if to in ("mujoco", "drake") else _bad_engine(to, "--to"), out, motion,
                        _timing(speed, hold, extra_lift), scenario_file=scenario)
    for f in files:
        typer.echo(str(f))


def _bad_engine(value: str, key: str):
    raise ScenarioError(f"must be mujoco or drake (got {value!r})", key=key)


@app.command("engine-replay")
def engine_replay(plan_dir: Path = typer.Argument(..., help="folder written by `fingerlift plan` (its plan.json)"),
                  engine: str = typer.Option(..., "--engine", help="mujoco or drake"),
                  out: Optional[Path] = typer.Option(None, "--out", help="output folder "
                                                     "(default PLAN_DIR/<engine>-replay-<motion>)"),
                  motion: str = typer.Option("path", help="path (the planned path) or straight (the straight squeeze)"),
                  speed: float = typer.Option(0.005, help="speed along the motion in the plan's coordinates (m/s)"),
                  hold: float = typer.Option(1.0, help="hold at the end (s)"),
                  extra_lift: float = typer.Option(0.005, "--extra-lift", help="rise of both fingertips after the goal (m)"),
                  scenario: Optional[Path] = typer.Option(None, "--scenario", help="the scenario TOML, for a plan.json "
                                                          "without scenario_input"),
                  quiet: bool = typer.Option(False, "--quiet", "-q", help="no progress messages")):
    """Drive the fingertips along the plan in an engine; compare with fingerlift (comparison.json, .png)."""
    from .engines.run import replay_plan

    if engine not in ("mujoco", "drake"):
        _bad_engine(engine, "--engine")
    data, files = replay_plan(plan_dir, engine, out, motion, _timing(speed, hold, extra_lift),
                              scenario_file=scenario, progress=_say(quiet))
    e = data["engine_result"]
    onset = ", ".join("none" if x is None else f"{x:.3f}" for x in e["slip_onset"])
    lift = "none" if e["lift_off"] is None else f"{e['lift_off']:.3f}"
    typer.echo(f"{engine}: lift-off at {lift} of the motion; slip onset (fingers 1, 2) {onset}; "
               f"{'lifted and held' if e['lifted_and_held'] else 'not lifted and held'}; wrote {files[0]}")


def _message(exc: BaseException) -> str:
    """One line: the error's text with line breaks folded."""
    return " ".join(str(exc).split())


def main(argv: list[str] | None = None) -> int:
    """Entry point: runs the app and turns every failure into its exit status (module docstring).

    ``--debug`` (anywhere on the line) prints the traceback of an error as well.
    """
    argv = list(sys.argv[1:] if argv is None else argv)
    debug = "--debug" in argv
    argv = [a for a in argv if a != "--debug"]

    def trace() -> None:
        if debug:
            traceback.print_exc()

    from .output import STOP

    def terminated(signum, frame):  # SIGTERM and Ctrl-C unwind as an interrupt: staging folders are removed
        STOP.set()  # and nothing is committed, even if library code swallows the interrupt
        raise KeyboardInterrupt

    def unraisable(info, hook=sys.unraisablehook):  # an interrupt raised inside a C callback (numba's
        if isinstance(info.exc_value, KeyboardInterrupt):  # compiler) is lost there: STOP stops the
            STOP.set()  # run instead, and "Exception ignored ... Traceback" is not printed
        else:
            hook(info)

    STOP.clear()
    previous_hook, sys.unraisablehook = sys.unraisablehook, unraisable

    in_main_thread = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGTERM, terminated) if in_main_thread else None
    previous_int = signal.signal(signal.SIGINT, terminated) if in_main_thread else None  # Ctrl-C alike
    try:
        rc = app(args=argv, standalone_mode=False, prog_name="fingerlift")
    except InputError as exc:
        trace()
        typer.echo(f"fingerlift: error: {_message(exc)}", err=True)
        return EXIT_BAD_INPUT
    except typer.Exit as exc:
        if _interrupted(exc):  # typer turns an interrupt into Exit(130), silently
            typer.echo("fingerlift: interrupted", err=True)
            return EXIT_INTERRUPTED
        return exc.exit_code
    except (typer.Abort, KeyboardInterrupt):
        typer.echo("fingerlift: interrupted", err=True)
        return EXIT_INTERRUPTED
    except OSError as exc:  # reading or writing a file failed while working: name it
        if _interrupted(exc):
            typer.echo("fingerlift: interrupted", err=True)
            return EXIT_INTERRUPTED
        trace()
        where = exc.filename or ""
        typer.echo(f"fingerlift: error: {where}{': ' if where else ''}{exc.strerror or _message(exc)}", err=True)
        return EXIT_BAD_INPUT
    except Exception as exc:
        if _interrupted(exc):  # an interrupt that a library's clean-up masked (the GIF writer's IndexError)
            typer.echo("fingerlift: interrupted", err=True)
            return EXIT_INTERRUPTED
        if hasattr(exc, "exit_code") and hasattr(exc, "show"):  # usage errors (click's, or typer's vendored click)
            exc.show()
            return exc.exit_code
        trace()
        typer.echo(f"fingerlift: internal error: {type(exc).__name__}: {_message(exc)} "
                   "(a bug; run again with --debug for the traceback)", err=True)
        return EXIT_INTERNAL
    finally:
        sys.unraisablehook = previous_hook
        if in_main_thread:
            signal.signal(signal.SIGTERM, previous)
            signal.signal(signal.SIGINT, previous_int)
    if rc == EXIT_INTERRUPTED or STOP.is_set():  # typer turned an interrupt into Exit(130), silently
        typer.echo("fingerlift: interrupted", err=True)
        return EXIT_INTERRUPTED
    return rc if isinstance(rc, int) else EXIT_OK


if __name__ == "__main__":
    sys.exit(main())

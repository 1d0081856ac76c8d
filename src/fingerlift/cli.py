"""The ``fingerlift`` command line: a thin layer over the library.

Exit status: 0 success; 1 valid scenario but no plan; 2 bad input (message naming the file
and key, no traceback, nothing in the output directory changed).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Optional

import typer

from .errors import ScenarioError

app = typer.Typer(add_completion=False, no_args_is_help=True, pretty_exceptions_enable=False,
                  help="Plan two-finger movements that lift a deformable 2D object off a table.")


def _say(quiet: bool):
    def say(msg: str) -> None:
        if not quiet:
            typer.echo(f"fingerlift: {msg}", err=True)
    return say


@app.command()
def show(scenario: Path = typer.Argument(..., help="scenario TOML file"),
         out: Path = typer.Option(..., "--out", help="output directory"),
         magnify: float = typer.Option(1.0, help="magnification of the drawn displacements")):
    """Draw the object at rest under gravity and write a JSON summary."""
    from .scenario import load_scenario
    from .output import show_scenario

    sc = load_scenario(scenario)
    if magnify <= 0:
        raise ScenarioError("must be > 0", key="--magnify")
    files = show_scenario(sc, out, magnify=magnify)
    for f in files:
        typer.echo(str(f))
    summary = Path(out) / "summary.json"
    warning = json.loads(summary.read_text()).get("warning") if summary.exists() else None
    if warning:  # the resting ring is unstable or crosses itself under exact mechanics
        typer.echo(warning, err=True)


@app.command()
def plan(scenario: Path = typer.Argument(..., help="scenario TOML file"),
         out: Path = typer.Option(..., "--out", help="output directory for plan.json and figures"),
         seed: Optional[int] = typer.Option(None, help="override the scenario's seed"),
         figures: bool = typer.Option(True, "--figures/--no-figures", help="draw the figures"),
         quiet: bool = typer.Option(False, "--quiet", "-q", help="no progress messages")):
    """Plan, replay, and write DIR/plan.json and the figures."""
    from .scenario import load_scenario
    from .output import plan_and_write
    from .planning.trust import trust_warning

    sc = load_scenario(scenario)
    if seed is not None and seed < 0:
        raise ScenarioError("must be >= 0", key="--seed")
    result = plan_and_write(sc, out, seed=seed, figures=figures, progress=_say(quiet))
    data = result.to_json()
    if data["feasible"]:
        typer.echo(f"plan found: goal work {data['work']:.4g} J, {len(data['path']) - 2} turn(s); "
                   f"straight squeeze {'succeeds' if data['straight']['feasible'] else 'fails'}; wrote {out / 'plan.json'}")
    else:
        typer.echo(f"no plan: {data['reason']}; wrote {out / 'plan.json'}")
    nonlinear = data.get("nonlinear") or {}
    warning = nonlinear.get("warning") or trust_warning(nonlinear)  # one line: what fails under exact mechanics
    if warning and (data["feasible"] or not nonlinear.get("rest_stable", True)):
        typer.echo(warning, err=True)
    if not data["feasible"]:
        raise typer.Exit(1)


@app.command()
def sweep(scenario: Path = typer.Argument(..., help="scenario TOML file"),
          out: Path = typer.Option(..., "--out", help="SQLite store (created or resumed)"),
          stride: int = typer.Option(1, help="every K-th node is a candidate finger node"),
          trials: int = typer.Option(5, help="planning attempts per placement"),
          workers: int = typer.Option(1, help="local worker processes"),
          scheduler: Optional[str] = typer.Option(None, help="Dask distributed scheduler address"),
          max_iterations: Optional[int] = typer.Option(
              None, help="planner budget per trial, overriding [planner] max_iterations (part of the store's identity)"),
          quiet: bool = typer.Option(False, "--quiet", "-q", help="no progress bar")):
    """Plan every finger placement (resumable); results go to an SQLite store."""
    from .scenario import load_scenario
    from .sweep import SweepOptions, run_sweep

    sc = load_scenario(scenario)
    for key, value in (("--stride", stride), ("--trials", trials), ("--workers", workers),
                       ("--max-iterations", 1 if max_iterations is None else max_iterations)):
        if value < 1:
            raise ScenarioError("must be >= 1", key=key)
    if max_iterations is not None:
        sc = sc.replace(planner={"max_iterations": max_iterations})
    summary = run_sweep(sc, out, SweepOptions(stride=stride, trials=trials), workers=workers,
                        scheduler=scheduler, progress=not quiet)
    typer.echo(summary)


@app.command()
def report(store: Path = typer.Argument(..., help="SQLite store written by `fingerlift sweep`"),
           out: Path = typer.Option(..., "--out", help="output directory"),
           csv: bool = typer.Option(True, "--csv/--no-csv", help="also export the rows as CSV")):
    """Maps, statistics and a Markdown summary of a sweep."""
    from .sweep.report import write_report

    for f in write_report(store, out, csv=csv):
        typer.echo(str(f))


def main(argv: list[str] | None = None) -> int:
    """Entry point: runs the app, turning input errors into exit status 2 without traceback."""
    try:
        rc = app(args=argv, standalone_mode=False)
    except ScenarioError as exc:
        typer.echo(f"fingerlift: error: {exc}", err=True)
        return 2
    except typer.Exit as exc:
        return exc.exit_code
    except typer.Abort:
        typer.echo("fingerlift: aborted", err=True)
        return 130
    except Exception as exc:  # usage errors (click's, or typer's vendored click) carry exit code 2
        if hasattr(exc, "exit_code") and hasattr(exc, "show"):
            exc.show()
            return exc.exit_code
        raise
    return rc if isinstance(rc, int) else 0


if __name__ == "__main__":
    sys.exit(main())

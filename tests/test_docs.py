"""Every fenced command of the documentation (README.md and docs/*.md) is run by a test.

By default every command is checked without running it: a ``fingerlift`` command's sub-command,
options and values parse as the command line parses them, a ``python`` script or ``-c`` code
exists and compiles, and every file under examples/ or benchmarks/ it names exists. The slow test
runs every page's commands in order in a fresh folder (tests/doc_commands.py), except those of
:data:`LONG`, whose numbers a named test re-derives, and the tutorial and README, which
tests/test_tutorial.py and tests/test_readme.py run and compare with their pasted output.
"""

from __future__ import annotations

import ast
import importlib.util
import shlex

import pytest
from conftest import ROOT
from doc_commands import commands, parts, prepare, run_steps, steps

PAGES = sorted((ROOT / "docs").glob("*.md")) + [ROOT / "README.md"]
#: run (and their output compared) by their own tests
OWN_TESTS = {"tutorial.md": "tests/test_tutorial.py", "README.md": "tests/test_readme.py"}
#: commands of minutes to hours: the test that runs them, or re-derives the numbers the page quotes
LONG = {
    "fingerlift sweep examples/ellipse_hollow.toml --out ellipse.sqlite --trials 5 --workers 2 --max-iterations 200":
        "tests/test_slow.py::test_the_sweeps_pages_whole_map_numbers",
    "fingerlift report ellipse.sqlite --out report/": "tests/test_slow.py::test_the_sweeps_pages_whole_map_numbers",
    "fingerlift sweep examples/ellipse_solid_area.toml --out solid.sqlite --stride 2 --trials 5 --workers 2 "
    "--max-iterations 20": "tests/test_slow.py::test_the_solids_pages_sweep_numbers",
    "fingerlift report solid.sqlite --out report_solid/": "tests/test_slow.py::test_the_solids_pages_sweep_numbers",
    "fingerlift sweep examples/ellipse_hollow.toml --out lin.sqlite --stride 6 --trials 1 --workers 2 "
    "--max-iterations 200": "tests/test_slow.py::test_the_exact_mechanics_pages_linear_against_exact_counts",
    "fingerlift sweep examples/ellipse_hollow.toml --out nl.sqlite --stride 6 --trials 1 --workers 2 "
    "--max-iterations 200 --mechanics nonlinear":
        "tests/test_slow.py::test_the_exact_mechanics_pages_linear_against_exact_counts",
    "fingerlift report lin.sqlite --out cmp --compare nl.sqlite":
        "tests/test_slow.py::test_the_exact_mechanics_pages_linear_against_exact_counts",
    # the 3-D examples: minutes of CPU each; the slow test plans each again and compares with the table's rows
    "python benchmarks/examples3d.py ex3d --json ex3d/rows.json":
        "tests/solid3d/test_examples3d.py::test_example_plans_as_the_table_says",
    "fingerlift plan examples/solid3d/sponge_block.toml --out ex3d/sponge_block --no-figures":
        "tests/solid3d/test_examples3d.py::test_example_plans_as_the_table_says",
    "fingerlift plan examples/solid3d/soft_ellipsoid.toml --out ex3d/soft_ellipsoid --no-figures":
        "tests/solid3d/test_examples3d.py::test_example_plans_as_the_table_says",
    "fingerlift plan examples/solid3d/paper_cup.toml --out ex3d/paper_cup --no-figures":
        "tests/solid3d/test_examples3d.py::test_example_plans_as_the_table_says",
    "fingerlift plan examples/solid3d/potato_scan.toml --out ex3d/potato_scan --no-figures":
        "tests/solid3d/test_examples3d.py::test_example_plans_as_the_table_says",
    # a Dask scheduler and workers in the background: the test starts a local cluster instead
    "dask scheduler --host 127.0.0.1 --port 8786 --no-dashboard &": "tests/sweep/test_sweep.py::test_dask_cluster_identical",
    "dask worker tcp://127.0.0.1:8786 --nworkers 2 --nthreads 1 --no-dashboard &":
        "tests/sweep/test_sweep.py::test_dask_cluster_identical",
    "fingerlift sweep examples/ellipse_hollow.toml --out ellipse12.sqlite --stride 12 --trials 2 --max-iterations 200 "
    "--scheduler tcp://127.0.0.1:8786": "tests/sweep/test_sweep.py::test_dask_cluster_identical",
}


def documented() -> list[tuple[str, str]]:
    """(page name, command) of every fenced command."""
    return [(page.name, command) for page in PAGES for command in commands(page)]


def check_command(command: str, saved: set[str] = frozenset()) -> None:
    """Parse one command as it would run, without running it (``saved``: the files its page has the
    reader save)."""
    import typer.main

    from fingerlift.cli import app

    cli = typer.main.get_command(app)
    for part in parts(command):
        args = shlex.split(part.rstrip("&").strip())
        if args[0] == "fingerlift":
            assert args[1] in cli.commands, f"{part}: no command {args[1]!r}"
            cli.commands[args[1]].make_context(args[1], args[2:])  # raises on an unknown option or a bad value
        elif args[0] == "python":
            if args[1] == "-c":
                ast.parse(args[2])
            elif args[1] == "-m":
                assert importlib.util.find_spec(args[2]) is not None, f"{part}: no module {args[2]}"
            else:
                assert args[1] in saved or (ROOT / args[1]).is_file(), f"{part}: no script {args[1]}"
        else:
            assert args[0] == "dask", f"{part}: an unknown program (add it here, and how a test runs it)"
        for arg in args[1:]:
            if arg.startswith(("examples/", "benchmarks/")):
                assert (ROOT / arg).exists(), f"{part}: {arg} does not exist"


@pytest.mark.parametrize("page, command", documented())
def test_every_fenced_command_parses(page, command):
    check_command(command, {s.target for s in steps(ROOT / ("README.md" if page == "README.md" else f"docs/{page}"))
                            if s.kind != "run"})


def test_every_long_command_is_documented_and_names_a_test():
    """No stale entry, and each names a test function that exists."""
    everywhere = {command for _, command in documented()}
    for command, test in LONG.items():
        assert command in everywhere, f"no page shows {command!r} any more"
        path, _, name = test.partition("::")
        assert f"def {name}(" in (ROOT / path).read_text(encoding="utf-8"), test
    for page, test in OWN_TESTS.items():
        assert (ROOT / test).is_file()


@pytest.mark.slow
@pytest.mark.parametrize("page", [p for p in PAGES if p.name not in OWN_TESTS], ids=lambda p: p.name)
def test_every_fenced_command_runs(page, tmp_path):
    """A page's commands, in order, in a fresh folder, with the exit status each note states
    (about a minute each for the paper's and the solids' pages)."""
    run_steps([s for s in steps(page) if s.kind != "run" or s.target not in LONG], prepare(tmp_path))


def test_every_module_has_its_api_page():
    """Each module of the package is rendered by one of docs/api/*.md (``::: fingerlift.x.y``), and
    each API page is in mkdocs.yml's nav: a new module without reference docs fails here."""
    src = ROOT / "src"
    modules = {
        ".".join(p.relative_to(src).with_suffix("").parts).removesuffix(".__init__")
        for p in (src / "fingerlift").rglob("*.py")
    }
    rendered = set()
    for page in (ROOT / "docs" / "api").glob("*.md"):
        rendered |= {line.split()[1] for line in page.read_text().splitlines() if line.startswith("::: ")}
    # the command line is documented as commands (docs/cli.md); private helpers are not modules
    missing = sorted(m for m in modules - rendered if m != "fingerlift.cli" and not m.rsplit(".", 1)[-1].startswith("_"))
    assert not missing, f"modules without an API page: {missing}"
    nav = (ROOT / "mkdocs.yml").read_text()
    unlisted = [p.name for p in (ROOT / "docs" / "api").glob("*.md") if f"api/{p.name}" not in nav]
    assert not unlisted, f"API pages not in mkdocs.yml's nav: {unlisted}"

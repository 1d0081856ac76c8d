"""The README runs as written: its library snippet saved as a script, and its five-minute tour
(whose own shape and commands are the tutorial's, tests/test_tutorial.py)."""

from __future__ import annotations

import ast
import os
import re
import shutil
import subprocess
import sys

import pytest
from conftest import ROOT
from doc_commands import commands, prepare, run_steps, steps

README = ROOT / "README.md"
TUTORIAL = ROOT / "docs" / "tutorial.md"


def library_snippet() -> str:
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    section = text[text.index("## Library"):]
    return re.search(r"```python\n(.*?)```", section, flags=re.S).group(1)


def test_the_snippet_guards_its_work_for_worker_processes():
    """A process pool re-imports the main script (spawn): only imports may run at its top level."""
    tree = ast.parse(library_snippet())
    for node in tree.body:
        if isinstance(node, (ast.Import, ast.ImportFrom)):
            continue
        assert isinstance(node, ast.If) and ast.unparse(node.test) == "__name__ == '__main__'", ast.unparse(node)


@pytest.mark.slow
def test_the_snippet_runs_as_a_script(tmp_path):
    """Saved as a file and run from a folder holding the examples (about a minute on 2 cores)."""
    shutil.copytree(ROOT / "examples", tmp_path / "examples")
    script = tmp_path / "snippet.py"
    script.write_text(library_snippet())
    env = {**os.environ, "PYTHONPATH": str(ROOT / "src")}
    done = subprocess.run([sys.executable, str(script)], cwd=tmp_path, env=env, capture_output=True, text=True,
                          timeout=1800)
    assert done.returncode == 0, done.stderr
    first, second = done.stdout.strip().splitlines()[-2:]
    assert first.startswith("True ")
    assert "7140 placements" in second and int(second.split()[-1]) % 5 == 0  # 5 trials per swept placement


def test_the_tours_own_shape_is_the_tutorials():
    """The README's scenario and its commands are the tutorial's (which runs them and compares
    their output by default), apart from the Quick start and the paper example's plan.json."""
    readme, tutorial = steps(README), steps(TUTORIAL)
    files = {s.target: s.text for s in readme if s.kind == "write"}
    assert files and all(files[s.target] == s.text for s in tutorial if s.kind == "write" and s.target in files)
    ours = commands(README)
    quick_start = ours[:2]
    assert quick_start == ["pip install -e . && fingerlift plan examples/paper_fig3.toml --out out/paper",
                           "pip install -e '.[test,ompl,dask,solid3d,mujoco]' && python -m pytest -q"]
    others = [c for c in ours[2:] if "out/paper" not in c]
    assert others and set(others) <= set(commands(TUTORIAL)), set(others) - set(commands(TUTORIAL))


def test_ci_runs_the_quick_starts_test_command():
    """.ci/run installs and tests as the Quick start's second command does (with at least its extras)."""
    import re

    def extras(line: str) -> set[str]:
        m = re.fullmatch(r"pip install -e '\.\[([\w,-]+)\]' && python -m pytest -q", line.strip())
        return set(m.group(1).split(",")) if m else set()

    ours = extras(commands(README)[1])
    ci = [extras(line) for line in (ROOT / ".ci" / "run").read_text(encoding="utf-8").splitlines()]
    assert ours and any(ours <= theirs for theirs in ci)


@pytest.mark.slow
def test_the_readme_runs_as_written(tmp_path):
    """The Quick start's plan (without its installation), the tour's plan.json one-liner, the own
    shape and the sweep, in order in a fresh folder (about a minute)."""
    run_steps(steps(README), prepare(tmp_path))

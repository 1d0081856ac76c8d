"""The README's library snippet runs as written when saved as a script."""

from __future__ import annotations

import ast
import os
import re
import shutil
import subprocess
import sys

import pytest
from conftest import ROOT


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

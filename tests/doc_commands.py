"""Run the fenced commands of a documentation page as a reader would, and compare their output.

A page is read as a sequence of steps, in order:

* a ```` ```toml ```` or ```` ```python ```` block whose first line is ``# NAME.EXT: ...`` (or just
  ``# NAME.EXT``) is a file the reader saves: it is written as shown;
* such a block whose first line is ``# add to NAME.EXT`` is appended to that file;
* a ```` ```console ```` block holds commands, each on a line starting with ``$ ``, each followed
  by its output as pasted (stdout and stderr as a terminal shows them);
* a ```` ```bash ```` block holds commands, one a line, whose output is not shown; a trailing
  note ``# exit N: ...`` gives the exit status the command is expected to end with (default 0).

:func:`run_steps` runs them in a folder (a copy of the checkout's examples), each command in a
fresh process with this checkout's ``src`` first on the path, and checks the exit status (0) and
the output: the text must be equal, integers too, other numbers equal to 1 % or one unit of
their last printed decimal (printed round-off differs between machines), timings and progress bars are not compared, and the folder's path is shown as
:data:`SHOWN_ROOT`.
"""

from __future__ import annotations

import math
import os
import re
import shlex
import shutil
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
#: the checkout folder as the pasted outputs show it
SHOWN_ROOT = "/home/you/fingerlift"
FENCE = re.compile(r"^```(\w*)[^\n]*\n(.*?)^```", flags=re.S | re.M)
FILE_MARK = re.compile(r"#\s*([\w.-]+\.(?:toml|py))\s*(?::.*)?$")
ADD_MARK = re.compile(r"#\s*add to\s+([\w.-]+\.(?:toml|py))\s*$")
NUMBER = re.compile(r"-?\d+(?:\.\d+)?(?:e[-+]?\d+)?")
TIMING = re.compile(r"\bin \d+(?:\.\d+)? s\b|\d+(?:\.\d+)? placements/s|\d+:\d\d:\d\d")


@dataclass
class Step:
    kind: str           # "write", "append" or "run"
    target: str         # file name, or the command line
    text: str | None    # file content, or the pasted output (None: not shown)
    section: str        # the page's "## " heading above the step
    exit: int = 0       # the exit status a command should end with


def fenced_blocks(text: str) -> list[tuple[str, str, int]]:
    """(language, body, offset) of every fenced block of a Markdown text."""
    return [(m.group(1), m.group(2), m.start()) for m in FENCE.finditer(text)]


def steps(page: Path) -> list[Step]:
    """The page's files and commands, in order."""
    text = page.read_text(encoding="utf-8")
    headings = [(m.start(), m.group(1)) for m in re.finditer(r"^## (.*)$", text, flags=re.M)]
    out = []
    for lang, body, at in fenced_blocks(text):
        section = next((h for pos, h in reversed(headings) if pos < at), "")
        first = body.splitlines()[0] if body.strip() else ""
        if lang in ("toml", "python"):
            if m := ADD_MARK.match(first):
                out.append(Step("append", m.group(1), body, section))
            elif m := FILE_MARK.match(first):
                out.append(Step("write", m.group(1), body, section))
        elif lang == "console":
            for chunk in re.split(r"^\$ ", body, flags=re.M)[1:]:
                command, _, expected = chunk.partition("\n")
                out.append(Step("run", command.strip(), expected, section))
        elif lang in ("bash", "sh", "shell"):
            for line in body.splitlines():
                command = strip_note(line)
                if command:
                    m = re.search(r"#\s*exit (\d+)", line[len(command):])
                    out.append(Step("run", command, None, section, int(m.group(1)) if m else 0))
    return out


def commands(page: Path) -> list[str]:
    """Every command line of a page's fenced shell blocks (console and bash), notes removed."""
    return [s.target for s in steps(page) if s.kind == "run"]


def strip_note(line: str) -> str:
    """A shell line without its trailing ``# note`` (a ``#`` outside quotes, after a blank)."""
    quote = None
    for i, c in enumerate(line):
        if quote:
            quote = None if c == quote else quote
        elif c in "'\"":
            quote = c
        elif c == "#" and (i == 0 or line[i - 1].isspace()):
            return line[:i].strip()
    return line.strip()


def argv(command: str) -> list[str]:
    """The process to start for a documented command (``fingerlift`` and ``python`` of this
    interpreter, so that a test runs the code of this checkout)."""
    args = shlex.split(command)
    if args[0] == "fingerlift":
        return [sys.executable, "-c", "import sys; from fingerlift.cli import main; sys.exit(main())", *args[1:]]
    if args[0] == "python":
        return [sys.executable, *args[1:]]
    return args


def environment() -> dict[str, str]:
    return {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT / "src"), os.environ.get("PYTHONPATH", "")]),
            "PYTHONUNBUFFERED": "1", "COLUMNS": "200", "MPLBACKEND": "Agg"}


def normalized(text: str, folder: Path) -> list[str]:
    lines = []
    for line in text.replace(str(folder), SHOWN_ROOT).splitlines():
        if "━" in line or not line.strip():  # a progress bar: its rate and times vary
            continue
        lines.append(TIMING.sub("<time>", line.rstrip()))
    return lines


def same_line(expected: str, actual: str, rel: float = 1e-2) -> bool:
    """Equal text; numbers within ``rel`` of each other or one unit of their last printed decimal
    (round-off differs between machines), integers equal."""
    if NUMBER.sub("#", expected) != NUMBER.sub("#", actual):
        return False
    for a, b in zip(NUMBER.findall(expected), NUMBER.findall(actual)):
        decimals = len(a.split(".")[1]) if "." in a and "e" not in a else 0
        if not decimals and "e" not in a:  # an integer: a count, a node, an index
            if int(a) != int(b):
                return False
        elif not math.isclose(float(a), float(b), rel_tol=rel, abs_tol=1.01 * 10.0 ** -decimals if decimals else 0.0):
            return False
    return True


def differences(expected: str, actual: str, folder: Path) -> list[str]:
    """Lines of the pasted output that the run does not reproduce (empty: it matches)."""
    e, a = normalized(expected, folder), normalized(actual, folder)
    if len(e) != len(a):
        return [f"{len(e)} lines pasted, {len(a)} printed:", *e, "---", *a]
    return [f"pasted:  {x}\nprinted: {y}" for x, y in zip(e, a) if not same_line(x, y)]


def prepare(folder: Path) -> Path:
    """A folder holding what a fresh checkout holds that the pages use (examples, benchmarks)."""
    for name in ("examples", "benchmarks"):
        shutil.copytree(ROOT / name, folder / name)
    return folder


#: parts of a ``a && b`` line that a test does not run: the installation (the test runs in an
#: installed checkout already) and the test suite itself
NOT_RUN = ("pip install", "python -m pytest")


def parts(command: str) -> list[str]:
    """The commands of a line ``a && b && ...`` that a test runs."""
    return [p.strip() for p in command.split("&&") if not p.strip().startswith(NOT_RUN)]


def run_steps(page_steps: list[Step], folder: Path, timeout: float = 1800) -> None:
    """Run ``page_steps`` in ``folder``; an AssertionError names the first step that fails."""
    for step in page_steps:
        path = folder / step.target
        if step.kind == "write":
            path.write_text(step.text, encoding="utf-8")
        elif step.kind == "append":
            with path.open("a", encoding="utf-8") as f:
                f.write("\n" + step.text)
        else:
            for command in parts(step.target):
                done = subprocess.run(argv(command), cwd=folder, env=environment(), stdout=subprocess.PIPE,
                                      stderr=subprocess.STDOUT, text=True, timeout=timeout)
                assert done.returncode == step.exit, \
                    f"$ {command}  (section {step.section!r}) exited {done.returncode}, not {step.exit}:\n{done.stdout}"
                if step.text is not None:
                    diff = differences(step.text, done.stdout, folder)
                    assert not diff, f"$ {command}  (section {step.section!r}): output differs\n" + "\n".join(diff)


if __name__ == "__main__":  # print what each command of a page prints now, to paste: python tests/doc_commands.py PAGE
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        folder = prepare(Path(tmp))
        for step in steps(Path(sys.argv[1])):
            if step.kind != "run":
                run_steps([step], folder)
                continue
            done = subprocess.run(argv(step.target), cwd=folder, env=environment(), stdout=subprocess.PIPE,
                                  stderr=subprocess.STDOUT, text=True)
            print(f"$ {step.target}   [exit {done.returncode}]")
            print(done.stdout.replace(str(folder), SHOWN_ROOT), end="")

"""The viewer page (index.html): its size and its open time in headless Chromium.

Plans the example (examples/ellipse_hollow.toml; with ``--solid`` also the solid area example,
examples/ellipse_solid_area.toml) with ``fingerlift plan``'s own writer, then opens each page
``--repeat`` times in one headless Chromium session (Debian's chromium and chromium-driver,
offline flags: :mod:`fingerlift.viz.viewer.browser`). The open time runs from the navigation to
the moment Bokeh reports every view drawn and idle; the first open (cold: Chromium's caches
empty) is printed apart from the median of the others, beside the median time the page's main
thread was busy (Chrome's TaskDuration: CPU work, steadier than wall time on a shared machine).
Each open alternates with one of a minimal Bokeh page (one figure and a slider, the same inlined
library), and their ratio is printed: the page's own cost, whatever the machine's load. Also
prints the time to write the page.
Targets: the example's page under 5 MB and opened in under 2 s.

    PYTHONPATH=src python benchmarks/bench_viewer.py [--repeat N] [--solid]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import fingerlift as fl
from fingerlift.output import plan_and_write
from fingerlift.viz.viewer import browser as chromium
from fingerlift.viz.viewer import write_plan_viewer

ROOT = Path(__file__).resolve().parents[1]
SIZE_TARGET = 5e6  # bytes
OPEN_TARGET = 2.0  # s


def minimal_page(path: Path) -> Path:
    """The smallest Bokeh page with the same inlined library: one figure with one line and a slider."""
    from bokeh.layouts import column
    from bokeh.models import Slider
    from bokeh.plotting import figure

    from fingerlift.viz.viewer.page import save_page

    fig = figure(width=400, height=300)
    fig.line([0, 1], [0, 1])
    return save_page(column(fig, Slider(start=0, end=1, value=0, step=1)), path, "minimal")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=7, help="opens of each page (first one cold)")
    ap.add_argument("--solid", action="store_true", help="also the solid area example (about 15 s to plan)")
    args = ap.parse_args(argv)
    reason = chromium.missing()
    if reason:
        print(f"cannot run: {reason}", file=sys.stderr)
        return 2
    examples = ["ellipse_hollow.toml"] + (["ellipse_solid_area.toml"] if args.solid else [])
    rows = []
    with tempfile.TemporaryDirectory() as tmp, chromium.Browser(1400, 1000) as b:
        minimal = minimal_page(Path(tmp) / "minimal.html")
        b.open(minimal)
        for name in examples:
            out = Path(tmp) / name.replace(".toml", "")
            result = plan_and_write(fl.load_scenario(ROOT / "examples" / name), out)
            page = out / "index.html"
            t0 = time.perf_counter()
            write_plan_viewer(result, Path(tmp))  # the page again, timed alone
            write_s = time.perf_counter() - t0
            opens, busy, base = [], [], []
            for _ in range(args.repeat):  # alternating with the minimal page: both see the same load
                opens.append(b.open(page))
                busy.append(b.busy())  # a navigation starts the page's metrics afresh
                base.append(b.open(minimal))
            errors = [e for e in b.console() if e["level"] == "SEVERE"]
            rows.append((name, page.stat().st_size, write_s, opens[0], float(np.median(opens[1:] or opens)),
                         float(np.median(busy)), float(np.median(base)), len(errors)))
    print(f"{'page of':26s} {'size (MB)':>9s} {'write (s)':>9s} {'first open (s)':>14s} "
          f"{'median open (s)':>15s} {'main thread (s)':>15s} {'minimal page (s)':>16s} {'ratio':>6s} {'errors':>6s}")
    for name, size, write_s, first, median, busy, base, errors in rows:
        print(f"{name:26s} {size / 1e6:9.2f} {write_s:9.2f} {first:14.2f} {median:15.2f} {busy:15.2f} {base:16.2f} "
              f"{median / base:6.2f} {errors:6d}")
    name, size, _, first, median, busy, base, _ = rows[0]
    print(f"\n{name}: {size / 1e6:.2f} MB (target < {SIZE_TARGET / 1e6:g} MB: "
          f"{'met' if size < SIZE_TARGET else 'NOT met'}); opens in {median:.2f} s median, {first:.2f} s cold "
          f"(target < {OPEN_TARGET:g} s: {'met' if max(first, median) < OPEN_TARGET else 'NOT met'}); "
          f"main thread busy {busy:.2f} s per open; {median / base:.2f} times the open time of a minimal Bokeh page "
          f"({base:.2f} s) measured alternately; {args.repeat} opens")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

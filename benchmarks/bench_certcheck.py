"""Check time against search time of the certificate checker (fingerlift.certcheck).

One placement of the shipped ellipse with no path at all (fingers on nodes 7 and 15) is certified
with first grids of 2^2, 2^4, 2^5 and 2^6 cells per axis, which give certificates of about 10^3,
10^4, 10^5 and 3 x 10^5 cells; each is then checked. Printed per certificate: its cells, the
search's CPU time, the check's CPU time (and of it the model's derivation from the scenario), and
their ratio. Medians of ``--repeat`` runs, search and check alternating in one process.

    PYTHONPATH=src python benchmarks/bench_certcheck.py [--levels 2 4 5] [--repeat 3] [--fingers 7 15]
        [--baseline REV]

``--baseline REV`` also checks each certificate with the checker of git revision REV (its
src/fingerlift/certcheck.py, loaded as a module of its own; the checker imports nothing of
fingerlift), in the same loop, and prints its check time and ratio beside today's.

``--fingers 90 40`` (examples/certify/ellipse_unreachable.toml's placement) gives a certificate of
about 1,500 cells.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import fingerlift as fl
from fingerlift import certcheck
from fingerlift.hollow.certify import CertifyOptions, certify_scenario

ROOT = Path(__file__).resolve().parents[1]


def checker_at(rev: str):
    """The module fingerlift.certcheck as of git revision ``rev``."""
    text = subprocess.run(["git", "-C", str(ROOT), "show", f"{rev}:src/fingerlift/certcheck.py"], check=True,
                          capture_output=True, text=True).stdout
    path = Path(tempfile.mkdtemp()) / "certcheck_baseline.py"
    path.write_text(text)
    spec = importlib.util.spec_from_file_location("certcheck_baseline", path)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod
    spec.loader.exec_module(mod)
    return mod


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--levels", type=int, nargs="+", default=[2, 4, 5, 6])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--fingers", type=int, nargs=2, default=[7, 15], help="the placement's finger nodes")
    ap.add_argument("--baseline", metavar="REV", help="also time the checker of this git revision")
    args = ap.parse_args(argv)
    base = checker_at(args.baseline) if args.baseline else None
    sc = fl.load_scenario(ROOT / "examples" / "ellipse_hollow.toml")
    pts = sc.outline
    f1, f2 = args.fingers
    sc = sc.replace(grasp={"fingers": [pts[f1].tolist(), pts[f2].tolist()]})
    head = "| first grid | cells | search (s) | check (s) | of it the model (s) | check / search |"
    if base:
        head += f" check at {args.baseline} (s) | of it the model (s) | check / search |"
    print(head)
    print("|---" * (head.count("|") - 1) + "|")
    for level in args.levels:
        opts = CertifyOptions(max_seconds=np.inf, max_cells=2_000_000, start_level=level)
        search, check, model, bcheck, bmodel = [], [], [], [], []
        for _ in range(args.repeat):
            t0 = time.process_time()
            v, _, _ = certify_scenario(sc, opts)
            search.append(time.process_time() - t0)
            assert v.verdict == "unreachable", v.reason
            data = json.loads(json.dumps(v.certificate.to_json()))
            t0 = time.process_time()
            pl = data["placement"]
            certcheck.derive(data["scenario"], data["nodes"], pl["fingers"], pl["supports"])
            model.append(time.process_time() - t0)
            t0 = time.process_time()
            ok, msg = certcheck.check(data)
            check.append(time.process_time() - t0)
            assert ok, msg
            if base:
                t0 = time.process_time()
                base.derive(data["scenario"], data["nodes"], pl["fingers"], pl["supports"])
                bmodel.append(time.process_time() - t0)
                t0 = time.process_time()
                ok, msg = base.check(data)
                bcheck.append(time.process_time() - t0)
                assert ok, msg
        cells = len(data["kept"]) + len(data["removed"])
        s, c, m = (statistics.median(x) for x in (search, check, model))
        line = f"| 2^{level} | {cells:,} | {s:.3f} | {c:.3f} | {m:.3f} | {c / s:.1f} |"
        if base:
            bc, bm = statistics.median(bcheck), statistics.median(bmodel)
            line += f" {bc:.3f} | {bm:.3f} | {bc / s:.1f} |"
        print(line, flush=True)


if __name__ == "__main__":
    main()

"""Check time against search time of the certificate checker (fingerlift.certcheck).

One placement of the shipped ellipse with no path at all (fingers on nodes 7 and 15) is certified
with first grids of 2^2, 2^4, 2^5 and 2^6 cells per axis, which give certificates of about 10^3,
10^4, 10^5 and 3 x 10^5 cells; each is then checked. Printed per certificate: its cells, the
search's CPU time, the check's CPU time (and of it the model's derivation from the scenario), and
their ratio. Medians of ``--repeat`` runs, search and check alternating in one process.

    PYTHONPATH=src python benchmarks/bench_certcheck.py [--levels 2 4 5] [--repeat 3] [--fingers 7 15]

``--fingers 90 40`` (examples/certify/ellipse_unreachable.toml's placement) gives a certificate of
about 1,500 cells.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from pathlib import Path

import numpy as np

import fingerlift as fl
from fingerlift import certcheck
from fingerlift.hollow.certify import CertifyOptions, certify_scenario

ROOT = Path(__file__).resolve().parents[1]


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--levels", type=int, nargs="+", default=[2, 4, 5, 6])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--fingers", type=int, nargs=2, default=[7, 15], help="the placement's finger nodes")
    args = ap.parse_args(argv)
    sc = fl.load_scenario(ROOT / "examples" / "ellipse_hollow.toml")
    pts = sc.outline
    f1, f2 = args.fingers
    sc = sc.replace(grasp={"fingers": [pts[f1].tolist(), pts[f2].tolist()]})
    print("| first grid | cells | search (s) | check (s) | of it the model (s) | check / search |")
    print("|---|---|---|---|---|---|")
    for level in args.levels:
        opts = CertifyOptions(max_seconds=np.inf, max_cells=2_000_000, start_level=level)
        search, check, model = [], [], []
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
        cells = len(data["kept"]) + len(data["removed"])
        s, c, m = (statistics.median(x) for x in (search, check, model))
        print(f"| 2^{level} | {cells:,} | {s:.2f} | {c:.2f} | {m:.2f} | {c / s:.1f} |", flush=True)


if __name__ == "__main__":
    main()

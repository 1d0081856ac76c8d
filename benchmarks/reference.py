"""Reference results that a move of code must leave unchanged, bit for bit.

Writes (``--write FILE``) or compares against (``--check FILE``) the SHA-256 digests of:

* ``<example>.plan.json``: ``plan.json`` of every scenario in ``examples/`` (seed 1, figures
  off), as ``fingerlift plan`` writes it;
* ``sweep_stride12.json``: every row of a stride-12 sweep of ``examples/ellipse_hollow.toml``
  (3 trials, budget 200), timing columns left out.

``python benchmarks/reference.py --check benchmarks/reference.json`` exits 0 when every result in it is
identical (results it does not hold, such as a newer example's, are listed) and 1 naming those that differ. The committed ``benchmarks/reference.json`` was
written before the package was reorganized into sub-packages.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
import tempfile
from pathlib import Path

import fingerlift as fl
from fingerlift.output import dumps
from fingerlift.sweep import SweepOptions, read_exclusions, read_rows, run_sweep

ROOT = Path(__file__).resolve().parents[1]
TIMING = {"seconds"}  # columns that are measured, not computed


def results() -> dict[str, str]:
    """File name -> canonical text of every reference result."""
    out = {}
    for path in sorted((ROOT / "examples").glob("*.toml")):
        scenario = fl.load_scenario(path)
        out[f"{path.stem}.plan.json"] = dumps(fl.plan(scenario, seed=1).to_json())
    scenario = fl.load_scenario(ROOT / "examples" / "ellipse_hollow.toml").replace(planner={"max_iterations": 200})
    with tempfile.TemporaryDirectory() as tmp:
        store = Path(tmp) / "s.sqlite"
        run_sweep(scenario, store, SweepOptions(stride=12, trials=3))
        rows = [{k: v for k, v in r.items() if k not in TIMING} for r in read_rows(store)]
        rows.sort(key=lambda r: (r["finger1"], r["finger2"], r["trial"]))
        excluded = sorted(read_exclusions(store), key=lambda r: (r["finger1"], r["finger2"]))
    out["sweep_stride12.json"] = dumps({"rows": rows, "excluded": excluded})
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    group = parser.add_mutually_exclusive_group(required=True)
    group.add_argument("--write", type=Path, help="write the digests to FILE")
    group.add_argument("--check", type=Path, help="compare with the digests in FILE")
    args = parser.parse_args(argv)
    now = {name: hashlib.sha256(text.encode()).hexdigest() for name, text in results().items()}
    if args.write:
        args.write.write_text(json.dumps(now, indent=1, sort_keys=True) + "\n")
        print(f"wrote {len(now)} digests to {args.write}")
        return 0
    ref = json.loads(args.check.read_text())
    differ = sorted(name for name in ref if now.get(name) != ref[name])
    if differ:
        print(f"differ from {args.check}: {', '.join(differ)}")
        return 1
    new = sorted(set(now) - set(ref))
    print(f"all {len(ref)} reference results identical" + (f" (not in the reference: {', '.join(new)})" if new else ""))
    return 0


if __name__ == "__main__":
    sys.exit(main())

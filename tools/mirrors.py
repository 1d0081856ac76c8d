"""Which modules of the package have no test file named after them.

Tests mirror the modules: the tests of ``src/fingerlift/<pkg>/<module>.py`` are in
``tests/<pkg>/test_<module>.py``, or ``tests/<pkg>/test_<pkg>_<module>.py`` where two packages
have a module of that name (every test file's name is unique); a module of a sub-package
(``hollow/certify/bounds.py``) may also name its sub-package (``tests/hollow/test_certify_bounds.py``);
a module at the top (``scenario.py``) has ``tests/test_<module>.py``. Package faces
(``__init__.py``) are not counted.

Usage (from the repository's root)::

    python tools/mirrors.py            # the modules without a mirror test file, and the count
    python tools/mirrors.py --all      # every module with its mirror file or "-"
"""

from __future__ import annotations

import argparse
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "src" / "fingerlift"


def mirrors(module: Path) -> list[Path]:
    """The test files that would be ``module``'s mirror (existing or not)."""
    parts = module.relative_to(PACKAGE).with_suffix("").parts
    name, packages = parts[-1], parts[:-1]
    if not packages:
        return [ROOT / "tests" / f"test_{name}.py"]
    folder = ROOT / "tests" / packages[0]
    out = [folder / f"test_{name}.py"] + [folder / f"test_{p}_{name}.py" for p in packages]
    if len(packages) > 1:
        out.append(ROOT / "tests" / Path(*packages) / f"test_{name}.py")
    return out


def table() -> list[tuple[str, str | None]]:
    """(module path, its mirror test file or None) for every module of the package."""
    rows = []
    for module in sorted(PACKAGE.rglob("*.py")):
        if module.name == "__init__.py":
            continue
        found = next((m for m in mirrors(module) if m.exists()), None)
        rows.append((str(module.relative_to(ROOT)), None if found is None else str(found.relative_to(ROOT))))
    return rows


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--all", action="store_true", help="list every module with its mirror file")
    args = ap.parse_args()
    rows = table()
    missing = [m for m, t in rows if t is None]
    for m, t in rows:
        if args.all or t is None:
            print(f"{m}\t{t or '-'}")
    print(f"{len(missing)} of {len(rows)} modules have no mirror test file")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""docs/outputs.md against the code: the keys of plan.json (both object kinds) and the sweep store's columns.

The doc's tables follow a marker comment (``<!-- keys: hollow -->``, ``<!-- columns: results -->``,
...); their first cell is the key in backticks and their *present* cell is ``always`` or
``only when ...``. A key written by the code must be documented; a key documented ``always``
must be written whenever its parent object is (non-null) or its parent list is non-empty.
"""

from __future__ import annotations

import re
import sqlite3

import pytest
from conftest import EXAMPLES, ROOT

import fingerlift as fl

DOC = ROOT / "docs" / "outputs.md"


def doc_table(marker: str) -> dict[str, str]:
    """{key: present} of the table after ``<!-- marker -->`` in docs/outputs.md."""
    lines = DOC.read_text(encoding="utf-8").splitlines()
    start = lines.index(f"<!-- {marker} -->")
    rows = {}
    for line in lines[start + 1:]:
        if not line.startswith("|"):
            break
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        m = re.fullmatch(r"`([^`]+)`", cells[0])
        if m:
            assert cells[3] == "always" or cells[3].startswith("only when"), (marker, cells)
            assert m.group(1) not in rows, f"{m.group(1)} documented twice under {marker}"
            rows[m.group(1)] = cells[3]
    assert rows, f"no table after <!-- {marker} -->"
    return rows


def flatten(obj) -> tuple[set[str], set[str]]:
    """(keys, containers) of a JSON value: dotted keys with ``[]`` for list elements (every
    element of a list of dicts, and of lists of lists of dicts); containers are the paths of
    non-null objects and non-empty lists of objects ("" is the root)."""
    keys, containers = set(), {""}

    def walk(v, path):
        if isinstance(v, dict):
            containers.add(path)
            for k, sub in v.items():
                key = f"{path}.{k}" if path else k
                keys.add(key)
                walk(sub, key)
        elif isinstance(v, list):
            for item in v:
                if isinstance(item, (dict, list)):
                    walk(item, path + "[]")

    walk(obj, "")
    return keys, containers


def parent(key: str) -> str:
    return key.rsplit(".", 1)[0] if "." in key else ""


def check(written, documented: dict[str, str], what: str):
    keys, containers = flatten(written)
    missing_in_doc = sorted(keys - set(documented))
    assert not missing_in_doc, f"{what}: written but not in docs/outputs.md: {missing_in_doc}"
    absent = sorted(k for k, present in documented.items()
                    if present == "always" and parent(k) in containers and k not in keys)
    assert not absent, f"{what}: documented 'always' but not written: {absent}"


@pytest.fixture(scope="module")
def solid_plan():
    from fingerlift.plan import plan

    return plan(fl.load_scenario(EXAMPLES / "ellipse_solid.toml"))


def test_hollow_plan_json_keys_match_doc(ellipse_plan):
    check(ellipse_plan.to_json(), doc_table("keys: hollow"), "hollow plan.json")


def test_hollow_certificate_keys_match_doc():
    """The ``certificate`` object appears only when the planner fails: check its keys on a Verdict."""
    from fingerlift.hollow.certify import Verdict

    doc = {k: p for k, p in doc_table("keys: hollow").items() if k.startswith("certificate.")}
    keys, _ = flatten({"certificate": Verdict("unknown", "budget exhausted").summary()})
    assert keys - {"certificate"} == set(doc)


def test_solid_plan_json_keys_match_doc(solid_plan):
    check(solid_plan.to_json(), doc_table("keys: solid"), "solid plan.json")


def test_sweep_store_columns_match_doc(tmp_path, ellipse):
    from fingerlift.sweep.rows import SweepOptions
    from fingerlift.sweep.store import close_store, open_store

    path = tmp_path / "s.sqlite"
    close_store(open_store(path, ellipse, SweepOptions(stride=12, trials=1)))
    conn = sqlite3.connect(path)
    try:
        tables = {r[0] for r in conn.execute("SELECT name FROM sqlite_master WHERE type = 'table'")}
        assert tables == {"results", "verdicts", "excluded", "meta", "certificates", "candidates"}
        for table in sorted(tables):
            columns = [r[1] for r in conn.execute(f"PRAGMA table_info({table})")]
            assert columns == list(doc_table(f"columns: {table}")), table
        meta = {r[0] for r in conn.execute("SELECT key FROM meta")}
    finally:
        conn.close()
    assert meta == set(doc_table("rows: meta"))


def test_solid_segment_contact_keys_match_doc():
    """A coarse mesh with 5 mm fingertips (as tests/solid/test_between_nodes.py): contacts move onto
    the segments between nodes, so ``segment_contacts`` has elements, and the exact check runs with them."""
    from fingerlift.solid.plan import plan_solid

    sc = fl.load_scenario(EXAMPLES / "ellipse_solid.toml").replace(object={"nodes": 40},
                                                                   grasp={"finger_radius": 0.005, "mu": 0.45})
    js = plan_solid(sc).to_json()
    documented = doc_table("keys: solid")
    check(js, documented, "solid plan.json with segment contacts")
    keys, _ = flatten(js)
    prefix = "states[].segment_contacts[][]."
    assert {k for k in keys if k.startswith(prefix)} == {k for k in documented if k.startswith(prefix)}
    assert {"nonlinear.modes_consistent", "nonlinear.states_with_segment_contacts"} <= keys
    assert "nonlinear.error" not in keys

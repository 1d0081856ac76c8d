"""A sweep store keeps each proven verdict's certificate, and `check-certificate STORE` re-checks them."""

from __future__ import annotations

import json
import sqlite3
import tomllib
import zlib

import pytest
from rings import ring_toml

import fingerlift as fl
from fingerlift.cli import main
from fingerlift.sweep import SweepOptions, read_verdicts, run_sweep
from fingerlift.sweep.certificates import PROVEN, check_store, read_certificate



@pytest.fixture(scope="module")
def store(tmp_path_factory):
    scenario = fl.Scenario.from_dict(tomllib.loads(ring_toml(name="certificate-ring")))
    path = tmp_path_factory.mktemp("certificates") / "s.sqlite"
    run_sweep(scenario, path, SweepOptions(stride=4, trials=1))
    return path


def test_every_proven_verdict_has_its_certificate(store):
    proven = [(v["finger1"], v["finger2"], v["verdict"]) for v in read_verdicts(store) if v["verdict"] in PROVEN]
    assert proven  # the test can fail
    with sqlite3.connect(store) as conn:
        blobs = {(a, b): d for a, b, d in conn.execute("SELECT finger1, finger2, data FROM certificates")}
    assert set(blobs) == {(a, b) for a, b, _ in proven}
    for a, b, verdict in proven:
        data = read_certificate(blobs[(a, b)])
        assert data["verdict"] == verdict and data["placement"]["fingers"] == [a, b]
        assert len(blobs[(a, b)]) < len(json.dumps(data)) / 2  # compressed


def test_check_certificate_on_a_store(store, tmp_path, capsys):
    assert main(["check-certificate", str(store)]) == 0
    assert "proven verdicts checked valid" in capsys.readouterr().out
    assert main(["check-certificate", str(store), "--sample", "1"]) == 0
    assert main(["check-certificate", str(store), "--sample", "0"]) == 2
    # a tampered certificate and a missing one: exit 1, each named
    bad = tmp_path / "bad.sqlite"
    bad.write_bytes(store.read_bytes())
    with sqlite3.connect(bad) as conn:
        (a, b, data), *rest = conn.execute("SELECT finger1, finger2, data FROM certificates ORDER BY finger1, finger2")
        d = read_certificate(data)
        d["removed"].pop()
        conn.execute("UPDATE certificates SET data = ? WHERE finger1 = ? AND finger2 = ?",
                     (zlib.compress(json.dumps(d).encode()), a, b))
        if rest:
            conn.execute("DELETE FROM certificates WHERE finger1 = ? AND finger2 = ?", rest[0][:2])
    rc, lines = check_store(bad)
    assert rc == 1 and f"({a}, {b})" in lines[0] and "digest mismatch" in lines[0]
    if rest:
        assert any("no certificate stored" in line for line in lines)
    assert main(["check-certificate", str(bad)]) == 1

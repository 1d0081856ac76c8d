"""Sweep stores written row by row for the report and statistics tests, so that what each placement
holds is known by construction (a plain module imported by name, as tests/rings.py)."""

from __future__ import annotations

import tomllib

from rings import ring_toml

import fingerlift as fl
from fingerlift.sweep.rows import TrialRow
from fingerlift.sweep.store import close_store, open_store, write_batch


def ring(mu: float = 0.8):
    """The 24-node ring of tests/rings.py as a scenario."""
    return fl.Scenario.from_dict(tomllib.loads(ring_toml(mu=mu)))


def row(pair, trial, planned, straight=False, work=1e-3, straight_work=None) -> TrialRow:
    """A trial's row with the given outcome (goal NULL, 5 iterations, no time)."""
    return TrialRow.of(pair, trial, planned=planned, straight=straight, work=work, goal=None,
                       straight_work=straight_work, segments=1 if planned else None, iterations=5, min_margin=None,
                       seconds=0.0)


def write_store(path, scenario, options, rows=(), exclusions=(), verdicts=()):
    """A store at ``path`` holding exactly these rows, exclusions and verdicts; returns ``path``."""
    conn = open_store(path, scenario, options)
    write_batch(conn, list(rows), list(exclusions), list(verdicts))
    close_store(conn)
    return path

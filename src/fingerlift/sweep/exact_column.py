"""The exact-mechanics column of a linear sweep: does a planned placement's plan survive the
exact check?

``verdicts.exact_ok`` (INTEGER, nullable) holds, for a placement whose verdict is 'planned',
plan.json's ``nonlinear.ok`` (:func:`fingerlift.hollow.exact.nonlinear_report`: the plan replayed
under geometrically exact mechanics lifts at its goal and keeps both forces in their narrowed
cones) of the placement's plan: its first planned trial, planned again from that trial's seed
(the RRT is deterministic given the seed), or the certifier's witness when no trial planned it.
1 or 0; NULL for every other placement, for a placement not checked yet, and in stores swept
without ``fingerlift sweep --exact-check``. The check costs about 0.24 s a placement, so it is
filled only on request, once per placement (not per trial), and only for hollow objects under
linear mechanics (an exact plan is already planned under that model).

Stores made before the column open as they are: the column is added (``ALTER TABLE ... ADD
COLUMN``, NULL everywhere) when a sweep asks for the check, and readers see NULL without it.
"""

from __future__ import annotations

import json
import sqlite3
from concurrent.futures import ProcessPoolExecutor
from functools import lru_cache

from ..errors import ScenarioError
from ..plan import KINDS, plan
from ..scenario import Scenario
from .placements import trial_seed

#: The column's name in the ``verdicts`` table.
COLUMN = "exact_ok"


def check_exact_column_scenario(scenario: Scenario) -> None:
    """Refuse (ScenarioError naming ``--exact-check``) what the column does not apply to."""
    if not KINDS[scenario.kind].exact_column:
        raise ScenarioError("the exact-mechanics column is for hollow objects (a solid's check costs more than "
                            "its plan)", key="--exact-check")
    if scenario.spec.mechanics.model != "linear":
        raise ScenarioError("the exact-mechanics column is for linear sweeps (an exact sweep's plans are "
                            "exact already)", key="--exact-check")


def has_column(conn: sqlite3.Connection) -> bool:
    return any(r[1] == COLUMN for r in conn.execute("PRAGMA table_info(verdicts)"))


def add_column(conn: sqlite3.Connection) -> None:
    """Add ``verdicts.exact_ok`` to a store that lacks it (NULL everywhere); nothing else changes."""
    if not has_column(conn):
        conn.execute(f"ALTER TABLE verdicts ADD COLUMN {COLUMN} INTEGER")


@lru_cache(maxsize=2)
def _sweeper(scenario_json: str):
    """The kind's sweep backend (``plan.KINDS``), built once per process."""
    scenario = Scenario.from_dict(json.loads(scenario_json))
    return KINDS[scenario.kind].sweeper_class()(scenario)


def placement_exact_ok(sweeper, pair: tuple[int, int], trial: int) -> int | None:
    """``nonlinear.ok`` (1 or 0) of the plan of ``pair`` from trial ``trial``'s seed (the
    certifier's witness if that trial's RRT fails); None when no plan comes out.

    ``sweeper`` is the sweep backend of a kind whose ``exact_column`` is set
    (:class:`~fingerlift.hollow.sweeper.HollowSweeper`): its ``model(pair)`` gives the placement's
    space and its two goals, which the kind's planner takes."""
    space, goal, straight_goal = sweeper.model(pair)
    result = plan(sweeper.scenario, trial_seed(sweeper.scenario, pair, trial), do_replay=False, space=space,
                  goals=(goal, straight_goal), certify=True)
    if not result.feasible:
        return None
    return int(bool(result.nonlinear_report()["ok"]))


def _work(args) -> list[tuple[int, int, int | None]]:
    scenario_json, items = args
    sweeper = _sweeper(scenario_json)
    return [(i, j, placement_exact_ok(sweeper, (i, j), t)) for i, j, t in items]


def pending(conn: sqlite3.Connection) -> list[tuple[int, int, int]]:
    """Planned placements without the column's value: (finger1, finger2, the trial to check), the
    first planned trial (0 when only the certifier planned it)."""
    return [tuple(r) for r in conn.execute(
        f"SELECT v.finger1, v.finger2, COALESCE((SELECT MIN(trial) FROM results r WHERE r.finger1 = v.finger1 "
        f"AND r.finger2 = v.finger2 AND r.planned = 1), 0) FROM verdicts v WHERE v.verdict = 'planned' "
        f"AND v.{COLUMN} IS NULL ORDER BY v.finger1, v.finger2")]


def fill_exact_column(conn: sqlite3.Connection, scenario: Scenario, workers: int = 1, batch: int = 16) -> int:
    """Fill ``verdicts.exact_ok`` for every planned placement that lacks it (resumable: one
    transaction per batch). Returns the number of placements checked now."""
    check_exact_column_scenario(scenario)
    add_column(conn)
    todo = pending(conn)
    if not todo:
        return 0
    text = json.dumps(scenario.to_dict(), sort_keys=True)
    chunks = [(text, todo[k:k + batch]) for k in range(0, len(todo), batch)]
    if workers > 1:
        with ProcessPoolExecutor(workers) as pool:
            results = pool.map(_work, chunks)
            for done in results:
                _write(conn, done)
    else:
        for chunk in chunks:
            _write(conn, _work(chunk))
    return len(todo)


def _write(conn: sqlite3.Connection, done) -> None:
    """One transaction (the store's connection is in autocommit mode)."""
    conn.execute("BEGIN IMMEDIATE")
    try:
        conn.executemany(f"UPDATE verdicts SET {COLUMN} = ? WHERE finger1 = ? AND finger2 = ?",
                         [(ok, i, j) for i, j, ok in done])
    except BaseException:
        conn.execute("ROLLBACK")
        raise
    conn.execute("COMMIT")

"""Graspable regions: sweeps over finger placements, in parallel and resumable (Section V).

The paper observes that "the planning success rate largely depends on the finger placement"
and tries every placement 5 times. A sweep does that for every unordered pair of candidate
finger nodes (every ``stride``-th node of the outline) and stores one row per (placement,
trial) in an SQLite store (format in ``shared/spec/interfaces.md``, "Sweep store").

Placements
    Finger 1 is the lower node index of the pair. Trial ``t`` of placement ``(i, j)`` draws
    all its randomness from ``numpy.random.SeedSequence([seed, i, j, t])``, with ``seed`` the
    scenario's, so outcomes depend neither on the order of the work nor on the number of
    workers.

Exclusion rule (pairs that cannot hold the object; table ``excluded``)
    ``support``
        A finger on one of the two table supports. The model has no finger there (the
        support is the table's contact), and a scenario with such a finger is invalid.
    ``no-lift-off``
        The reduced model has no valid lift-off state at all: no state with both support
        forces zero keeps both finger forces inside their narrowed friction cones. This is
        decided exactly, from the constraint polynomials along the lift-off line (eqs.
        19-23, :func:`~fingerlift.hollow.goal.least_work_goal`); no planner, however lucky, can
        lift the object there.
    ``isolated-start``
        The resting state is an isolated point of the C-space: every finger motion from rest
        pushes a force out of its narrowed cone at once, so no path leaves it (decided exactly
        from the first-order cone of valid directions, :func:`start_is_isolated`). The planner
        would spend its whole budget there without adding a single state.
    ``error``
        Planning the placement raised a numerical error (:data:`NUMERICAL_ERRORS`); the
        message is kept and the other placements go on.

    Only exact rules exclude: no heuristic. A rigid-body test (can forces inside the narrowed
    cones at the resting normals balance the weight?) and the rule of thumb "both fingers on
    one side below the centre of mass" are *not* used: on the paper's ellipse (120 nodes,
    every 4th) the rigid test fails for 25 of the 26 placements that only planning grasps,
    because the deformation turns the normals. Same-side pairs below the centre of mass are
    excluded when an exact rule says so (13 of 49 there) and planned otherwise.

Every other pair is planned ``trials`` times. Heavy per-object work (the object, its
stiffness, gravity load and resting state) is done once per object per worker process;
per placement the reduced model and the two goals (deterministic) are built once and shared
by its trials.

The store is written as results arrive, one transaction per batch of placements, with
``INSERT OR IGNORE`` under ``UNIQUE(finger1, finger2, trial)``, in WAL mode: a run killed at
any moment loses only the batches in flight, and rerunning the same command resumes. The
``meta`` table keeps the canonical JSON of the scenario and of the options and the
fingerlift version; a store is refused for any other (the number of workers is free).
"""

from __future__ import annotations

import itertools
import json
import math
import os
import sqlite3
import threading
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from contextlib import contextmanager
from dataclasses import asdict, dataclass
from functools import lru_cache
from multiprocessing import get_context
from pathlib import Path
from typing import Iterable, Iterator, NamedTuple

import numpy as np

from ..constants import VERSION as __version__
from ..errors import FingerliftError, ScenarioError
from ..hollow.cspace import HollowCSpace, PreparedRing
from ..hollow.goal import least_work_goal, straight_squeeze_goal
from ..hollow.planner import start_cone
from ..plan import plan
from ..scenario import MechanicsSpec, Scenario

#: Version of the store's tables (bumped when columns change).
SCHEMA_VERSION = 1


# -- options and rows -----------------------------------------------------------------
@dataclass(frozen=True)
class SweepOptions:
    """What a sweep computes (part of the store's identity).

    Attributes
    ----------
    stride : int
        Every ``stride``-th outline node (0, K, 2K, ...) is a candidate finger node.
    trials : int
        Planning attempts per placement.
    """

    stride: int = 1
    trials: int = 5

    def __post_init__(self):
        for key in ("stride", "trials"):
            if not isinstance(getattr(self, key), int) or getattr(self, key) < 1:
                raise ScenarioError("must be an integer >= 1", key=key)

    def to_dict(self) -> dict:
        return asdict(self)


class TrialRow(NamedTuple):
    """One row of the ``results`` table: trial ``trial`` of placement (``finger1``, ``finger2``).

    Lengths in m, work in J, angles in rad, time in s. NULL (None) where undefined. The
    comments describe rings; for solids the goal is the fingertip displacement basis @ Phi*
    of the trial's final goal estimate, ``work`` that of the replayed path (NULL without a
    plan), ``straight_work`` is NULL (no straight-squeeze goal) and ``min_margin`` is sampled
    at the replayed states (:func:`solid_min_margin`).

    When trial 0 of a ring placement reaches the goal from rest in one segment, the planner has
    drawn no random number, so every trial plans the same: the other trials repeat its row
    with ``seconds`` 0.
    """

    finger1: int
    finger2: int
    trial: int
    planned: int  # 1: a valid path to the valid least-work goal was found
    straight: int  # 1: the straight segment from rest to that goal is valid
    work: float | None  # work of the least-work lift-off goal, 1/2 Psi*^T C1 Psi*
    goal_1x: float | None  # the goal Psi* (finger 1 x, y, finger 2 x, y)
    goal_1y: float | None
    goal_2x: float | None
    goal_2y: float | None
    straight_work: float | None  # least work of a lift-off reachable by a straight squeeze
    segments: int | None  # segments of the post-processed path
    iterations: int | None  # planner iterations (samples drawn)
    min_margin: float | None  # least cone margin along the path (rad), exact
    seconds: float  # wall time of the trial (0 when it repeats trial 0, see below): not reproducible


#: Columns whose values are reproducible (everything but the timing).
OUTCOME_COLUMNS = TrialRow._fields[:-1]


class Exclusion(NamedTuple):
    """One row of the ``excluded`` table: a pair that cannot hold the object, and why."""

    finger1: int
    finger2: int
    rule: str  # "support", "no-lift-off", "isolated-start" or "error"
    reason: str


@dataclass(frozen=True)
class SweepTask:
    """A picklable batch of placements for a worker: the scenario travels as canonical JSON."""

    scenario_json: str
    trials: int
    pairs: tuple[tuple[int, int], ...]


@dataclass(frozen=True)
class BatchResult:
    """What a worker returns for a :class:`SweepTask`."""

    pairs: tuple[tuple[int, int], ...]
    rows: tuple[TrialRow, ...]
    exclusions: tuple[Exclusion, ...]


def canonical_json(data) -> str:
    """Key-sorted compact JSON: equal inputs give equal text."""
    return json.dumps(data, sort_keys=True, separators=(",", ":"), allow_nan=False)


# -- placements -----------------------------------------------------------------------
def candidate_nodes(scenario: Scenario, stride: int) -> np.ndarray:
    """Indices of the candidate finger nodes: every ``stride``-th outline node, from node 0."""
    return np.arange(0, len(scenario.outline), stride)


def placements(scenario: Scenario, stride: int) -> list[tuple[int, int]]:
    """All unordered pairs (i, j), i < j, of candidate finger nodes, before any exclusion."""
    return [(int(i), int(j)) for i, j in itertools.combinations(candidate_nodes(scenario, stride), 2)]


def table_exclusion(scenario: Scenario, pair: tuple[int, int]) -> Exclusion | None:
    """The ``support`` rule: an :class:`Exclusion` when a finger is on a table support."""
    supports = scenario.support_nodes or ()
    on = [i for i in pair if i in supports]
    if not on:
        return None
    return Exclusion(*pair, "support", f"finger on table support node {on[0]}")


def trial_seed(scenario: Scenario, pair: tuple[int, int], trial: int) -> np.random.SeedSequence:
    """The seed of one trial: ``SeedSequence([scenario seed, finger1, finger2, trial])``."""
    return np.random.SeedSequence([scenario.seed, pair[0], pair[1], trial])


def placement_scenario(scenario: Scenario, pair: tuple[int, int]) -> Scenario:
    """The scenario with its fingers on the nodes of ``pair`` (finger order as in the pair)."""
    pts = scenario.outline
    return scenario.replace(grasp={"fingers": [pts[pair[0]].tolist(), pts[pair[1]].tolist()]})


# -- the cone margin along a path -------------------------------------------------------
def _max_abs_angles(X: np.ndarray, D: np.ndarray) -> np.ndarray:
    """max over t in [0, 1] of |atan2(X(t), D(t))|, for quadratics given as rows (c0, c1, c2).

    d/dt (X / D) vanishes where X' D - X D' = 0, a quadratic (the cubic terms cancel), so
    the maximum is at an end or at one of its roots. A factor t common to X and D (forces
    vanish at rest, Psi = 0) is divided out first: the angle at t = 0 is then its limit.
    Roots that are complex or outside (0, 1) are replaced by t = 0, an end anyway.
    """
    rest = (X[:, :1] == 0.0) & (D[:, :1] == 0.0)
    shift = lambda c: np.where(rest, np.column_stack([c[:, 1:], np.zeros(len(c))]), c)  # noqa: E731
    X, D = shift(X), shift(D)
    q0 = X[:, 1] * D[:, 0] - X[:, 0] * D[:, 1]
    q1 = 2.0 * (X[:, 2] * D[:, 0] - X[:, 0] * D[:, 2])
    q2 = X[:, 2] * D[:, 1] - X[:, 1] * D[:, 2]
    with np.errstate(all="ignore"):  # stable quadratic formula; degenerate cases give nan or inf
        q = -0.5 * (q1 + np.copysign(np.sqrt(q1 * q1 - 4.0 * q2 * q0), q1))
        roots = np.column_stack([q / q2, q0 / q])
    roots = np.where((roots > 0.0) & (roots < 1.0), roots, 0.0)
    t = np.column_stack([np.zeros(len(X)), np.ones(len(X)), roots])  # (m, 4) candidates
    value = lambda c: c[:, :1] + t * (c[:, 1:2] + t * c[:, 2:])  # noqa: E731
    return np.abs(np.arctan2(value(X), value(D))).max(axis=1)


def path_min_margin(space, path: np.ndarray) -> float:
    """Least cone margin (rad) along a piecewise-linear path of a hollow C-space, exactly.

    The margin of finger i is atan(kappa mu) - |theta_i|, theta_i the angle between its force
    and its deformed normal (:meth:`~fingerlift.hollow.cspace.HollowCSpace.cone_margin`). On a
    segment both f . a and f x a are quadratics in t, read off the constraint polynomials
    (:meth:`~fingerlift.hollow.cspace.HollowCSpace.constraint_polynomials`), so the extreme angle is
    found in closed form (:func:`_max_abs_angles`), not by sampling.

    Parameters
    ----------
    space : HollowCSpace
    path : (k, 4) ndarray
        States Psi (m), k >= 2.
    """
    path = np.asarray(path, float)
    poly = space.constraint_polynomials(path[:-1], np.diff(path, axis=0))[:, :6]  # (k-1, 6, 3)
    cone = poly.reshape(-1, 3, 3)  # per segment and finger: k D - X, k D + X, D (one scale)
    X, D = (cone[:, 1] - cone[:, 0]) / 2, cone[:, 2]
    return float(np.arctan(space.k) - _max_abs_angles(X, D).max())


def start_is_isolated(space, tol: float = 1e-9) -> bool:
    """Whether the resting state Psi = 0 is an isolated point of a hollow C-space.

    At rest every finger force vanishes, so valid motions from rest form the polyhedral cone
    of :func:`fingerlift.hollow.planner.start_cone`; when it has no interior (margin <= ``tol``)
    every motion pushes a force out of its narrowed cone at once and no path, straight or
    curved, leaves the start. (A cone with an empty interior but a boundary ray is counted as
    isolated too: the planner could not follow such a ray.)
    """
    return start_cone(space)[1] <= tol


# -- the per-object backends -----------------------------------------------------------
class HollowSweeper:
    """Plans every trial of a placement on one ring; the object-wide work is done once.

    Parameters
    ----------
    scenario : Scenario
        A hollow scenario; its own finger placement is ignored.
    """

    def __init__(self, scenario: Scenario):
        self.scenario = scenario
        self.obj = scenario.build_object()
        self.prepared = PreparedRing.of(self.obj, scenario.support_nodes)

    def model(self, pair: tuple[int, int]):
        """The reduced model of a placement and its two goals (deterministic: once per placement)."""
        g = self.scenario.spec.grasp
        space = HollowCSpace.build(self.obj, pair, self.scenario.support_nodes, g.mu, g.kappa, prepared=self.prepared)
        return space, least_work_goal(space), straight_squeeze_goal(space)

    def placement(self, pair: tuple[int, int], trials: int) -> tuple[list[TrialRow], Exclusion | None]:
        """All trials of one placement, or the reason it cannot hold the object."""
        excluded = table_exclusion(self.scenario, pair)
        if excluded is not None:
            return [], excluded
        space, goal, straight_goal = self.model(pair)
        if not goal.feasible:
            return [], Exclusion(*pair, "no-lift-off", goal.reason)
        if start_is_isolated(space):
            return [], Exclusion(*pair, "isolated-start", "every finger motion from rest pushes a force out of its "
                                 "narrowed friction cone at once: no path leaves the resting state")
        margins: dict = {}  # trials often find the same path (always [0, goal] when straight)
        first = self._trial(pair, 0, space, (goal, straight_goal), margins)
        if first.planned and first.iterations == 0:  # the goal seen from rest, before any random draw:
            # every trial plans the same, so the others repeat trial 0 (and take no time)
            return [first] + [first._replace(trial=t, seconds=0.0) for t in range(1, trials)], None
        return [first] + [self._trial(pair, trial, space, (goal, straight_goal), margins)
                          for trial in range(1, trials)], None

    def _trial(self, pair, trial: int, space, goals, margins: dict) -> TrialRow:
        t0 = time.perf_counter()
        # with the model and goals given, plan() reads only the planner options from the
        # scenario: the sweep's own serves (placement_scenario would revalidate it per pair)
        result = plan(self.scenario, trial_seed(self.scenario, pair, trial), do_replay=False, space=space,
                      goals=goals)
        margin = None
        if result.feasible:
            key = result.path.path.tobytes()
            if key not in margins:
                margins[key] = path_min_margin(space, result.path.path)
            margin = margins[key]
        return self._row(pair, trial, result, margin, time.perf_counter() - t0)

    @staticmethod
    def _row(pair, trial, result, margin, seconds) -> TrialRow:
        ok, path = bool(result.feasible), result.path
        return TrialRow(
            pair[0], pair[1], trial, int(ok), int(bool(result.straight.valid)), result.goal.work,
            *(float(v) for v in result.goal.psi), result.straight_goal.work,
            len(path.path) - 1 if ok else None, int(path.iterations), margin, seconds)


def solid_min_margin(result) -> float:
    """Least cone margin (rad) over the replayed states of a solid plan: sampled, not exact.

    The margin of finger j is atan(kappa mu) - atan(|F_t| / F_n) for its aggregate force
    (F_t, F_n) (eqs. 29, 30); it is evaluated at every path vertex and at
    ``replay.states_per_segment`` states per segment (the solid C-space has no closed form).
    States where a finger carries no force beyond the contact model's tolerance (the start)
    are skipped.
    """
    from ..solid.contact import aggregate_forces

    model = result.space.model
    F = np.array([aggregate_forces(model, rep.state) for rep in result.states])  # (k, 2, 2): (F_t, F_n)
    loaded = np.linalg.norm(F, axis=-1) > model.tol_f  # not round-off (the start carries ~1e-15 N)
    angles = np.arctan2(np.abs(F[..., 0]), F[..., 1])[loaded]
    return float(np.arctan(result.space.kappa * model.mu) - angles.max())


class SolidSweeper:
    """Plans every trial of a placement on one solid (Section IV, :mod:`fingerlift.solid.plan`).

    The mesh, its boundary condensation and the resting state are built once per object (per
    worker); each placement only places its fingertips, and its trials share that space.

    A placement is excluded when the planner stops before any random choice, which makes every
    trial alike: ``contact`` (the fingertips cannot touch the resting object there: on a node
    on the table, overlapping the object, or cutting into the table) or ``no-lift-off`` (no
    squeeze makes the goal estimate of Section IV-B feasible).
    """

    def __init__(self, scenario: Scenario):
        from ..solid.space import SolidSpace

        self.scenario = scenario
        self.parts = SolidSpace.object_parts(scenario)  # the object-wide work, once

    def placement(self, pair: tuple[int, int], trials: int) -> tuple[list[TrialRow], Exclusion | None]:
        """All trials of one placement, or the reason it cannot hold the object."""
        from ..solid.contact import ContactError
        from ..solid.space import SolidSpace

        sc = placement_scenario(self.scenario, pair)
        try:
            space = SolidSpace.of(sc, parts=self.parts)
        except ContactError as exc:
            return [], Exclusion(*pair, "contact", str(exc))
        rows = []
        for trial in range(trials):
            t0 = time.perf_counter()
            result = plan(sc, trial_seed(self.scenario, pair, trial), space=space)
            if not result.rounds:
                return [], Exclusion(*pair, "no-lift-off", result.reason)
            rows.append(self._row(pair, trial, result, time.perf_counter() - t0))
        return rows, None

    @staticmethod
    def _row(pair, trial, result, seconds) -> TrialRow:
        ok = bool(result.feasible)
        goal = None if result.goal is None or result.goal.phi is None else result.space.basis @ result.goal.phi
        return TrialRow(
            pair[0], pair[1], trial, int(ok), int(bool(result.straight["feasible"])), result.work,
            *((None,) * 4 if goal is None else (float(v) for v in goal)), None,
            len(result.path) - 1 if ok else None, sum(r["iterations"] for r in result.rounds),
            solid_min_margin(result) if ok else None, seconds)


def _sweeper_class(kind: str):
    """The sweep backend of an object kind: built once per process from a scenario, it answers
    ``placement(pair, trials) -> (rows, exclusion)``."""
    return {"hollow": HollowSweeper, "solid": SolidSweeper}[kind]


#: Failures of the numerics of one placement, recorded as its ``error`` exclusion (programming
#: errors such as TypeError still stop the sweep).
NUMERICAL_ERRORS = (FingerliftError, ValueError, ArithmeticError, np.linalg.LinAlgError)


@lru_cache(maxsize=4)
def _sweeper(scenario_json: str):
    """The backend for a scenario, built once per process (workers keep it between batches)."""
    scenario = Scenario.from_dict(json.loads(scenario_json))
    return _sweeper_class(scenario.kind)(scenario)


def run_batch(task: SweepTask) -> BatchResult:
    """Worker entry point: plan every placement of a batch (picklable for processes and Dask)."""
    sweeper = _sweeper(task.scenario_json)
    rows, exclusions = [], []
    for pair in task.pairs:
        try:
            r, ex = sweeper.placement(tuple(pair), task.trials)
        except NUMERICAL_ERRORS as exc:  # deterministic: a rerun would fail alike
            r, ex = [], Exclusion(*pair, "error", f"{exc.__class__.__name__}: {exc}")
        rows.extend(r)
        if ex is not None:
            exclusions.append(ex)
    return BatchResult(task.pairs, tuple(rows), tuple(exclusions))


# -- executors --------------------------------------------------------------------------
def _batches(scenario_json: str, trials: int, pairs: list, batch_size: int) -> list[SweepTask]:
    return [SweepTask(scenario_json, trials, tuple(pairs[k:k + batch_size])) for k in range(0, len(pairs), batch_size)]


def default_batch_size(n_pairs: int, workers: int) -> int:
    """Placements per batch: about 16 batches per worker, between 1 and 16 placements."""
    return max(1, min(16, math.ceil(n_pairs / (16 * max(workers, 1)))))


def _exit_with_parent(parent: int) -> None:
    """Worker initializer: leave as soon as the sweep's process is gone (even after SIGKILL),
    instead of finishing batches nobody will store."""
    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(0.5)
        os._exit(1)

    threading.Thread(target=watch, daemon=True).start()


def _local_results(tasks: list[SweepTask], workers: int) -> Iterator[BatchResult]:
    if workers == 1:
        for task in tasks:
            yield run_batch(task)
        return
    # spawn, not fork: the progress bar runs a thread in this process
    with ProcessPoolExecutor(max_workers=workers, mp_context=get_context("spawn"), initializer=_exit_with_parent,
                             initargs=(os.getpid(),)) as pool:
        futures = [pool.submit(run_batch, task) for task in tasks]
        try:
            for fut in as_completed(futures):
                yield fut.result()
        finally:
            for fut in futures:
                fut.cancel()


def _dask_results(tasks: list[SweepTask], address: str) -> Iterator[BatchResult]:
    """Connect to the scheduler now (errors are ScenarioErrors), then stream the batches."""
    try:
        import distributed
    except ImportError:
        raise ScenarioError("needs Dask: pip install 'fingerlift[dask]'", key="--scheduler") from None
    try:
        client = distributed.Client(address, timeout="20s")
    except (OSError, TimeoutError, ValueError) as exc:
        raise ScenarioError(f"cannot connect to the Dask scheduler {address!r} ({exc})", key="--scheduler") from None
    return _dask_stream(client, tasks, distributed.as_completed)


def _dask_stream(client, tasks: list[SweepTask], completed) -> Iterator[BatchResult]:
    with client:
        futures = client.map(run_batch, tasks, pure=False)
        for fut in completed(futures):
            yield fut.result()
            fut.release()


def iter_results(scenario: Scenario, pairs: list[tuple[int, int]], trials: int, workers: int = 1,
                 scheduler: str | None = None, batch_size: int | None = None) -> Iterator[BatchResult]:
    """Plan ``trials`` trials of every pair, yielding batches as they finish (in any order).

    Parameters
    ----------
    scenario : Scenario
    pairs : list of (int, int)
        Placements, finger 1 first.
    trials : int
    workers : int
        Local worker processes (1: in this process). Ignored with ``scheduler``.
    scheduler : str, optional
        Address of a Dask distributed scheduler, e.g. ``"tcp://10.0.0.5:8786"``.
    batch_size : int, optional
        Placements per task; :func:`default_batch_size` when omitted.
    """
    _sweeper_class(scenario.kind)  # refuse unsupported kinds before starting workers
    size = batch_size or default_batch_size(len(pairs), workers)
    tasks = _batches(canonical_json(scenario.to_dict()), trials, list(pairs), size)
    if scheduler:
        return _dask_results(tasks, scheduler)
    return _local_results(tasks, workers)


# -- the store --------------------------------------------------------------------------
_COLUMN_TYPES = {"planned": "INTEGER NOT NULL", "straight": "INTEGER NOT NULL", "segments": "INTEGER",
                 "iterations": "INTEGER", "seconds": "REAL NOT NULL"}
_KEY = "finger1 INTEGER NOT NULL, finger2 INTEGER NOT NULL"
_SCHEMA = f"""
CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS results ({_KEY}, trial INTEGER NOT NULL,
    {", ".join(f"{c} {_COLUMN_TYPES.get(c, 'REAL')}" for c in TrialRow._fields[3:])},
    UNIQUE (finger1, finger2, trial));
CREATE TABLE IF NOT EXISTS excluded ({_KEY}, rule TEXT NOT NULL, reason TEXT NOT NULL,
    UNIQUE (finger1, finger2));
"""


@contextmanager
def _transaction(conn: sqlite3.Connection):
    """BEGIN IMMEDIATE ... COMMIT, or ROLLBACK on any exception (the connection is in autocommit mode)."""
    conn.execute("BEGIN IMMEDIATE")
    try:
        yield conn
    except BaseException:
        conn.execute("ROLLBACK")
        raise
    conn.execute("COMMIT")


def _connect(path: Path) -> sqlite3.Connection:
    conn = sqlite3.connect(path, timeout=60.0, isolation_level=None)
    try:
        conn.execute("PRAGMA journal_mode=WAL")
    except sqlite3.DatabaseError as exc:
        conn.close()
        raise ScenarioError(f"not an SQLite sweep store ({exc})", source=str(path)) from None
    conn.execute("PRAGMA synchronous=NORMAL")  # with WAL: a killed process loses no commit
    return conn


#: Scenario sections added after the first store format: left out of a store's identity while at
#: their defaults, so that stores made before them still resume.
_LATER_SECTIONS = {"mechanics": MechanicsSpec().model_dump(mode="json")}


def _identity(scenario: Scenario, options: SweepOptions) -> dict:
    data = scenario.to_dict()
    for name, default in _LATER_SECTIONS.items():
        if data.get(name) == default:
            del data[name]
    return {"schema": str(SCHEMA_VERSION), "scenario": canonical_json(data),
            "options": canonical_json(options.to_dict()), "fingerlift_version": __version__}


def _differences(old: dict, new: dict, prefix: str = "") -> list[str]:
    """Dotted keys where two JSON objects differ."""
    keys = sorted(set(old) | set(new))
    out = []
    for k in keys:
        a, b = old.get(k), new.get(k)
        if isinstance(a, dict) and isinstance(b, dict):
            out += _differences(a, b, f"{prefix}{k}.")
        elif a != b:
            out.append(f"{prefix}{k}")
    return out


def _check_identity(path: Path, stored: dict, wanted: dict) -> None:
    missing = [k for k in wanted if k not in stored]
    if missing:
        raise ScenarioError(f"not a fingerlift sweep store (meta lacks {', '.join(missing)})", source=str(path))
    for key, what in (("schema", "store format"), ("fingerlift_version", "fingerlift version")):
        if stored[key] != wanted[key]:
            raise ScenarioError(f"made with {what} {stored[key]}, this is {wanted[key]}; use a new store",
                                source=str(path))
    for key in ("scenario", "options"):
        if stored[key] != wanted[key]:
            diff = _differences(json.loads(stored[key]), json.loads(wanted[key]))
            raise ScenarioError(f"made with a different {key} (differs in {', '.join(diff) or 'its text'}); "
                                f"rerun with the original {key} or choose a new --out", source=str(path))


def open_store(path: str | Path, scenario: Scenario, options: SweepOptions) -> sqlite3.Connection:
    """Create the store, or open an existing one made with the same scenario and options.

    Raises
    ------
    ScenarioError
        The file is not a sweep store, or it was made with another scenario, other options,
        another store format or another fingerlift version (the message names the store).
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    conn = _connect(path)
    try:
        wanted = _identity(scenario, options)
        with _transaction(conn):
            for stmt in filter(str.strip, _SCHEMA.split(";")):
                conn.execute(stmt)
            stored = dict(conn.execute("SELECT key, value FROM meta"))
            if not stored:
                created = ("created", time.strftime("%Y-%m-%dT%H:%M:%S%z"))
                conn.executemany("INSERT INTO meta VALUES (?, ?)", [*wanted.items(), created])
                stored = wanted
        _check_identity(path, stored, wanted)
    except sqlite3.DatabaseError as exc:
        conn.close()
        raise ScenarioError(f"not a fingerlift sweep store ({exc})", source=str(path)) from None
    except BaseException:
        conn.close()
        raise
    return conn


def finished_pairs(conn: sqlite3.Connection, trials: int) -> set[tuple[int, int]]:
    """Placements already done: excluded, or with all ``trials`` rows."""
    done = {(i, j) for i, j in conn.execute("SELECT finger1, finger2 FROM excluded")}
    done |= {(i, j) for i, j in conn.execute(
        "SELECT finger1, finger2 FROM results GROUP BY finger1, finger2 HAVING COUNT(*) >= ?", (trials,))}
    return done


def write_batch(conn: sqlite3.Connection, rows: Iterable[TrialRow], exclusions: Iterable[Exclusion]) -> None:
    """Insert one batch in one transaction; rows already present are left as they are."""
    marks = ", ".join("?" * len(TrialRow._fields))
    with _transaction(conn):
        conn.executemany(f"INSERT OR IGNORE INTO results ({', '.join(TrialRow._fields)}) VALUES ({marks})", list(rows))
        conn.executemany("INSERT OR IGNORE INTO excluded (finger1, finger2, rule, reason) VALUES (?, ?, ?, ?)",
                         list(exclusions))


def _existing(path: str | Path) -> Path:
    path = Path(path)
    if not path.is_file():
        raise ScenarioError("no such sweep store", source=str(path))
    return path


def _query(path: str | Path, sql: str) -> list[dict]:
    path = _existing(path)
    conn = _connect(path)
    try:
        cur = conn.execute(sql)
        names = [c[0] for c in cur.description]
        return [dict(zip(names, r)) for r in cur]
    except sqlite3.DatabaseError as exc:
        raise ScenarioError(f"not a fingerlift sweep store ({exc})", source=str(path)) from None
    finally:
        conn.close()


def read_meta(store: str | Path) -> dict:
    """The store's ``meta`` table: ``scenario`` and ``options`` (parsed JSON), versions, creation time."""
    meta = {r["key"]: r["value"] for r in _query(store, "SELECT key, value FROM meta")}
    for key in ("scenario", "options"):
        if key in meta:
            meta[key] = json.loads(meta[key])
    return meta


def read_rows(store: str | Path) -> list[dict]:
    """Every row of ``results`` (columns of :class:`TrialRow`), ordered by placement and trial."""
    return _query(store, f"SELECT {', '.join(TrialRow._fields)} FROM results ORDER BY finger1, finger2, trial")


def read_exclusions(store: str | Path) -> list[dict]:
    """Every row of ``excluded`` (finger1, finger2, rule, reason), ordered by placement."""
    return _query(store, "SELECT finger1, finger2, rule, reason FROM excluded ORDER BY finger1, finger2")


# -- statistics -------------------------------------------------------------------------
@dataclass(frozen=True)
class PlacementStats:
    """The trials of one placement, summed up (work in J).

    Attributes
    ----------
    trials : int
        Rows present.
    successes : int
        Trials that planned a path to the least-work goal.
    straight : bool
        The straight squeeze to the goal is valid (in some trial: a solid's goal varies).
    work : float or None
        Work of the least-work lift-off goal (rings); of the first trial's plan (solids).
    straight_work : float or None
        Least work of a lift-off reachable by a straight squeeze (None: none is).
    """

    finger1: int
    finger2: int
    trials: int
    successes: int
    straight: bool
    work: float | None
    straight_work: float | None

    @property
    def rate(self) -> float:
        """Planning success rate over the trials."""
        return self.successes / self.trials

    @property
    def by_planning(self) -> bool:
        """Graspable by planning: some trial succeeded."""
        return self.successes > 0

    @property
    def by_straight(self) -> bool:
        """Graspable by a straight squeeze: to the best lift-off it can reach (rings), or
        straight to some trial's goal (solids, which have no straight-squeeze goal)."""
        return self.straight_work is not None or self.straight

    @property
    def saved(self) -> float | None:
        """Work saved by the planned goal against the straight squeeze's (J), when both lift.

        Differences within 1e-9 of the work are round-off of the two goal computations: 0.
        """
        if not self.by_planning or self.straight_work is None:
            return None
        saved = self.straight_work - self.work
        return 0.0 if abs(saved) <= 1e-9 * abs(self.straight_work) else saved


def placement_stats(rows: list[dict]) -> list[PlacementStats]:
    """Group rows (from :func:`read_rows`) by placement."""
    out = []
    for (i, j), group in itertools.groupby(rows, key=lambda r: (r["finger1"], r["finger2"])):
        group = list(group)
        first = group[0]
        out.append(PlacementStats(i, j, len(group), sum(r["planned"] for r in group),
                                  any(r["straight"] for r in group), first["work"], first["straight_work"]))
    return out


@dataclass(frozen=True)
class SweepSummary:
    """Counts over a store (work in J).

    Attributes
    ----------
    candidates : int
        Unordered pairs of candidate nodes.
    excluded : dict
        Excluded pairs per rule.
    swept : int
        Placements with at least one row.
    complete : int
        Placements with all their trials.
    by_planning, by_straight, by_straight_to_goal : int
        Placements graspable by planning (some trial succeeded), by a straight squeeze to the
        best lift-off it reaches, and by a straight squeeze to the least-work goal.
    median_saved : float or None
        Median over placements graspable both ways of the work saved by planning.
    """

    name: str
    stride: int
    trials: int
    candidates: int
    excluded: dict
    swept: int
    complete: int
    by_planning: int
    by_straight: int
    by_straight_to_goal: int
    median_saved: float | None

    @property
    def enlargement(self) -> float | None:
        """Graspable placements by planning over those by a straight squeeze."""
        return self.by_planning / self.by_straight if self.by_straight else None

    def text(self) -> str:
        """One line for the terminal."""
        excl = ", ".join(f"{n} {rule}" for rule, n in sorted(self.excluded.items())) or "none"
        factor = "n/a" if self.enlargement is None else f"x{self.enlargement:.3g}"
        saved = "n/a" if self.median_saved is None else f"{self.median_saved:.3g} J"
        return (f"{self.name}: {self.candidates} placements (stride {self.stride}), excluded {sum(self.excluded.values())} "
                f"({excl}); {self.complete}/{self.swept} swept placements complete x {self.trials} trials; "
                f"graspable by planning {self.by_planning}, by straight squeeze {self.by_straight} ({factor}); "
                f"median work saved {saved}")


def summarize(store: str | Path) -> SweepSummary:
    """The :class:`SweepSummary` of a store."""
    meta = read_meta(store)
    opts = SweepOptions(**meta["options"])
    scenario = Scenario.from_dict(meta["scenario"])
    stats = placement_stats(read_rows(store))
    excluded: dict[str, int] = {}
    for e in read_exclusions(store):
        excluded[e["rule"]] = excluded.get(e["rule"], 0) + 1
    saved = [s.saved for s in stats if s.saved is not None]
    return SweepSummary(scenario.name, opts.stride, opts.trials, len(placements(scenario, opts.stride)), excluded,
                        len(stats), sum(s.trials >= opts.trials for s in stats), sum(s.by_planning for s in stats),
                        sum(s.by_straight for s in stats), sum(s.straight for s in stats),
                        float(np.median(saved)) if saved else None)


# -- the sweep --------------------------------------------------------------------------
@contextmanager
def _progress(enabled: bool, total: int):
    """A rich progress bar over placements (rate and ETA) on stderr; yields ``advance(n)``."""
    if not enabled:
        yield lambda n: None
        return
    from rich.console import Console
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TaskProgressColumn,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    columns = (TextColumn("placements"), BarColumn(), MofNCompleteColumn(), TaskProgressColumn(),
               TextColumn("[progress.data.speed]{task.fields[rate]}"),
               TimeElapsedColumn(), TextColumn("ETA"), TimeRemainingColumn())
    with Progress(*columns, console=Console(stderr=True)) as bar:
        task = bar.add_task("sweep", total=total, rate="-")
        t0 = time.perf_counter()

        def advance(n: int) -> None:
            done = bar.tasks[0].completed + n
            bar.update(task, advance=n, rate=f"{done / max(time.perf_counter() - t0, 1e-9):.3g} placements/s")
        yield advance


def run_sweep(scenario: Scenario, store: str | Path, options: SweepOptions = SweepOptions(), workers: int = 1,
              scheduler: str | None = None, progress: bool = False, batch_size: int | None = None) -> str:
    """Sweep every placement of ``scenario`` into ``store`` (created, or resumed), return a summary line.

    Parameters
    ----------
    scenario : Scenario
        Its own finger placement is ignored.
    store : path
        SQLite file; an existing store must have been made with the same scenario and options.
    options : SweepOptions
        Stride and trials.
    workers : int
        Local worker processes (not part of the store's identity).
    scheduler : str, optional
        Dask distributed scheduler address; ``workers`` is then ignored.
    progress : bool
        Show a progress bar with rate and ETA on stderr.
    batch_size : int, optional
        Placements per task (and per transaction).

    Raises
    ------
    ScenarioError
        Unsupported object kind, bad store, store made with another scenario or options,
        Dask missing or unreachable.
    """
    if not isinstance(workers, int) or workers < 1:
        raise ScenarioError("must be an integer >= 1", key="workers")
    _sweeper_class(scenario.kind)
    conn = open_store(store, scenario, options)
    try:
        pairs = placements(scenario, options.stride)
        write_batch(conn, [], [e for e in (table_exclusion(scenario, p) for p in pairs) if e is not None])
        done = finished_pairs(conn, options.trials)
        todo = [p for p in pairs if p not in done]
        # a fixed shuffle spreads costly regions of the outline over the run: steadier ETA and load
        todo = [todo[k] for k in np.random.default_rng(0).permutation(len(todo))]
        t0 = time.perf_counter()
        with _progress(progress, len(todo)) as advance:
            for batch in iter_results(scenario, todo, options.trials, workers, scheduler, batch_size):
                write_batch(conn, batch.rows, batch.exclusions)
                advance(len(batch.pairs))
        elapsed = time.perf_counter() - t0
    finally:
        conn.close()
    return f"{summarize(store).text()}; {len(todo)} placements planned now in {elapsed:.1f} s; store {store}"

"""Graspable regions: sweeps over finger placements, in parallel and resumable (Section V).

Modules: :mod:`~fingerlift.sweep.placements` (pairs, the table rule, seeds),
:mod:`~fingerlift.sweep.sweepers` (the workers: each kind's sweep backend from ``plan.KINDS``), :mod:`~fingerlift.sweep.executors`
(local processes or Dask), :mod:`~fingerlift.sweep.store` (the SQLite store),
:mod:`~fingerlift.sweep.stats` (per placement and per map), :mod:`~fingerlift.sweep.run` (the sweep itself)
and :mod:`~fingerlift.sweep.report` (maps and summaries); for 3-D objects
:mod:`~fingerlift.sweep.layout3d` (the 3-D options and the candidate points in the store) and
:mod:`~fingerlift.sweep.report3d` (the map on the surface), plugged in through ``plan.KINDS``, whose
sweep backend lives beside its kind (:mod:`fingerlift.solid3d.sweeper`, with the candidate surface
points and pairs of :mod:`fingerlift.solid3d.placements`).

The paper observes that "the planning success rate largely depends on the finger placement"
and tries every placement 5 times. A sweep does that for every unordered pair of candidate
finger nodes (every ``stride``-th node of the outline) and stores one row per (placement,
trial) in an SQLite store (:mod:`fingerlift.sweep.store`).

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
        from the first-order cone of valid directions, :func:`~fingerlift.hollow.margins.start_is_isolated`). The planner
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

Verdicts (table ``verdicts``, one row per placement)
    'excluded' with the rule; 'planned' when a trial planned it (``found_by`` 'straight' or
    'rrt'); otherwise the certifier decides (:func:`fingerlift.hollow.certify.placement_verdict`):
    'planned' by a witness path, 'unreachable' with a proof that no valid lift-off state can be
    reached at all (docs/certificates.md), 'unreachable_within' with the bounded proof (no valid
    lift-off state while the fingers stay within the range in mm that ``detail`` states) or
    'unknown' (``found_by`` 'certificate'). A placement planned in any trial is never
    'unreachable' nor 'unreachable_within'. Each proof's certificate is kept, compressed, in the
    table ``certificates`` (:mod:`~fingerlift.sweep.certificates`; ``fingerlift
    check-certificate STORE.sqlite`` re-checks them).
    With ``fingerlift sweep --exact-check`` (linear sweeps of rings) the nullable column
    ``exact_ok`` says whether a planned placement's plan survives the exact-mechanics check
    (plan.json's ``nonlinear.ok``; :mod:`~fingerlift.sweep.exact_column`); NULL otherwise.

    Proven-impossible placements cost no trial: under the linear model each placement that is
    not excluded first goes to the certifier with a small budget of cells
    (:attr:`fingerlift.hollow.sweeper.HollowSweeper.PREPASS_CELLS`); when that proves it unreachable (or unreachable within a
    box that holds the planner's), no trial can plan (the planner never leaves that box), so the
    trials are not run and their rows record
    ``planned`` 0, ``straight`` 0, ``iterations`` NULL and ``seconds`` 0. Otherwise the trials
    run, and if all fail the same search continues up to the full budget. The search is
    deterministic and counted in cells, not seconds, so the verdicts, and which trials are
    skipped, depend neither on the machine nor on its load, and are those of a sweep that ran
    every trial first.

Under exact mechanics (``[mechanics] model = "nonlinear"``, ``fingerlift sweep --mechanics
nonlinear``)
    only the ``support`` rule excludes (no-lift-off and isolated-start are facts of the linear
    model); every other placement is planned under the exact model, and its trial rows record
    the exact plan (``planned``) and the exact straight squeeze (``straight``); ``min_margin`` is
    left empty (the linear margin would not describe the exact path). An unplanned placement's
    verdict is 'unknown': the certificates prove linear-model facts.

Every other pair is planned ``trials`` times. Heavy per-object work (the object, its
stiffness, gravity load and resting state) is done once per object per worker process;
per placement the reduced model and the two goals (deterministic) are built once and shared
by its trials.

Solids on a mesh graded toward the contacts (``[object] grading``)
    The mesh depends on where the fingers are, so the candidate nodes are those of the coarse
    outline the fingers snap to (``scenario.finger_outline``, ``nodes`` equally spaced nodes),
    and each placement is graded, meshed, condensed and put to rest once, in its worker; its
    trials share that. Each placement is planned as ``fingerlift plan`` plans the scenario with
    its fingers there.

The store is written as results arrive, one transaction per batch of placements, with
``INSERT OR IGNORE`` under ``UNIQUE(finger1, finger2, trial)``, in WAL mode: a run killed at
any moment loses only the batches in flight, and rerunning the same command resumes. The
``meta`` table keeps the canonical JSON of the scenario and of the options and the
fingerlift version; a store is refused for any other (the number of workers is free).
"""


from __future__ import annotations

from .executors import (  # noqa: F401
    default_batch_size,
    iter_results,
)
from .placements import (  # noqa: F401
    candidate_nodes,
    placement_scenario,
    placements,
    table_exclusion,
    trial_seed,
)
from .rows import (  # noqa: F401
    OUTCOME_COLUMNS,
    BatchResult,
    Exclusion,
    SweepOptions,
    SweepTask,
    TrialRow,
    VerdictRow,
    canonical_json,
)
from .run import (  # noqa: F401
    run_sweep,
)
from .stats import (  # noqa: F401
    PlacementStats,
    SweepSummary,
    placement_stats,
    summarize,
)
from .store import (  # noqa: F401
    SCHEMA_VERSION,
    close_store,
    finished_pairs,
    open_store,
    read_exclusions,
    read_meta,
    read_rows,
    read_verdicts,
    write_batch,
)
from .sweepers import (  # noqa: F401
    NUMERICAL_ERRORS,
    run_batch,
    sweeper_class,
)

"""The sweep of a 3-D object: its options, its candidate points in the store and its placements.

The candidates (well-spread surface points, and the pairs of them that can squeeze the object)
are the kind's geometry, :mod:`fingerlift.solid3d.placements`, which this module reaches through
the kind's sweeper in ``plan.KINDS`` (:class:`fingerlift.solid3d.sweeper.Solid3DSweeper`'s
``candidates``, ``candidates_from_rows`` and ``pairs``: sweep/ imports no kind); it fills in the sweep's
3-D defaults (``--points``, ``--angle``; ``--pairs mirror-x`` or ``mirror-z`` for the pairs across a
symmetry plane, their mirror errors kept in ``meta`` key ``mirror``) and keeps the chosen points in the store's table
``candidates`` and the object's surface in ``meta`` (key ``surface``), so that a report draws the
map without meshing the object again, and a resumed sweep checks that it chose the same points.
"""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np

from ..errors import ScenarioError
from ..scenario import Scenario
from .rows import SweepOptions, canonical_json
from .store import read_candidates, read_meta, write_candidates
from .sweepers import sweeper_class

#: Candidate points when ``--points`` is not given.
DEFAULT_POINTS = 24
#: Largest angle (degrees) between a pair's line and the inward normals when ``--angle`` is not given.
DEFAULT_ANGLE = 40.0


# -- what a sweep asks of a kind's layout (plan.KINDS' ``sweep_layout``) -------------------------------
def resolve_options(options: SweepOptions) -> SweepOptions:
    """The options with the 3-D defaults filled in (they are part of the store's identity).

    Raises
    ------
    ScenarioError
        ``stride`` other than 1 (3-D candidates are points: ``--points``).
    """
    if options.stride != 1:
        raise ScenarioError("not used by 3-D objects (their candidates are surface points: give --points)",
                            key="--stride")
    return replace(options, points=DEFAULT_POINTS if options.points is None else options.points,
                   angle=float(DEFAULT_ANGLE if options.angle is None else options.angle))


def prepare_scenario(scenario: Scenario) -> Scenario:
    """The scenario as the sweep's workers read it: a mesh file's path made absolute (the workers
    read the scenario without its file's folder)."""
    file = scenario.spec.object.file
    if file is None or Path(file).is_absolute() or scenario.source is None:
        return scenario
    return scenario.replace(object={"file": str((Path(scenario.source).parent / file).resolve())})


def start_store(conn, scenario: Scenario, options: SweepOptions) -> list[tuple[int, int]]:
    """Choose the candidate points, store them (or check them against the store's) with the
    object's surface, and return the placements to sweep."""
    kind = sweeper_class(scenario.kind)
    cands = kind.candidates(scenario, options.points, options.pairs) if options.pairs else \
        kind.candidates(scenario, options.points)
    obj = scenario.build_object()
    used, tris = np.unique(np.asarray(obj.surface, int), return_inverse=True)
    surface = {"nodes": np.asarray(obj.nodes, float)[used].tolist(), "triangles": tris.reshape(-1, 3).tolist()}
    write_candidates(conn, cands.rows(), surface)
    if options.pairs:
        write_mirror(conn, cands, options.pairs)
    return candidate_pairs(scenario, cands, options)


def write_mirror(conn, cands, plane: str) -> None:
    """Keep a mirror sweep's pairs in the store's ``meta`` (key ``mirror``): the plane, and per pair
    (2k, 2k + 1) the partner's distance from the exact mirror image and the mesh's resolution there
    (the longest surface edge at the partner node), both m."""
    rows = [{"pair": [2 * k, 2 * k + 1], "mirror_error": float(e), "resolution": float(r)}
            for k, (e, r) in enumerate(zip(cands.mirror_error, cands.resolution))]
    with conn:
        conn.execute("INSERT OR REPLACE INTO meta VALUES ('mirror', ?)", (canonical_json({"plane": plane, "pairs": rows}),))


def stored_mirror(store: str | Path) -> dict | None:
    """A mirror sweep's pairs kept in the store (:func:`write_mirror`), or None."""
    meta = read_meta(store)
    return json.loads(meta["mirror"]) if "mirror" in meta else None


def stored_points(store: str | Path, scenario: Scenario):
    """The candidate points kept in a store of the scenario's sweep (the kind's ``SurfacePoints``:
    ``nodes``, ``points`` in m, outward unit ``normals``)."""
    return sweeper_class(scenario.kind).candidates_from_rows(read_candidates(store))


def candidate_pairs(scenario: Scenario, cands, options: SweepOptions) -> list[tuple[int, int]]:
    """The placements among candidate points (the pairs within ``options.angle`` of both inward
    normals, or with ``options.pairs`` each point with its mirror partner)."""
    kind = sweeper_class(scenario.kind)
    return kind.pairs(cands, options.angle, options.pairs) if options.pairs else kind.pairs(cands, options.angle)


def stored_placements(store: str | Path, scenario: Scenario, options: SweepOptions) -> list[tuple[int, int]]:
    """The placements of a store, from its candidate points (no meshing)."""
    return candidate_pairs(scenario, stored_points(store, scenario), options)


def stored_surface(store: str | Path) -> tuple[np.ndarray, np.ndarray] | None:
    """The object's surface kept in a store: nodes (n, 3) in m and triangles (k, 3), or None."""
    meta = read_meta(store)
    if "surface" not in meta:
        return None
    data = json.loads(meta["surface"])
    return np.asarray(data["nodes"], float), np.asarray(data["triangles"], int)


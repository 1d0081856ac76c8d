"""The planner's seams, in the manner of OMPL: what a sampler, a motion validator and a path
simplifier must offer, and the sampling box every backend shares.

:func:`fingerlift.planning.rrt.rrt` talks only to these. The hollow pipeline plugs in the
vulnerability sampler of eq. (24) and the exact segment test (:mod:`fingerlift.hollow.planner`),
the solid pipeline a box sampler and the event-driven contact simulation
(:mod:`fingerlift.solid.space`); OMPL's planners take the same validator
(:mod:`fingerlift.hollow.ompl_backend`).
"""

from __future__ import annotations

from typing import Any, Callable, Protocol, runtime_checkable

import numpy as np


@runtime_checkable
class Sampler(Protocol):
    """Proposes the RRT's targets: ``sampler(rng) -> (d,) state``.

    A sampler may also offer ``take(rng, k) -> (k, d)``: the next ``k`` states of the same
    stream at once (:class:`BatchSampler`).
    """

    def __call__(self, rng: np.random.Generator) -> np.ndarray: ...


@runtime_checkable
class BatchSampler(Sampler, Protocol):
    def take(self, rng: np.random.Generator, k: int) -> np.ndarray: ...


@runtime_checkable
class MotionValidator(Protocol):
    """OMPL's motion validator: ``check_motion(a, b) -> (valid, last_valid_fraction)``.

    ``valid`` is True when every state of the straight motion a -> b is valid;
    ``last_valid_fraction`` in [0, 1] is how far along it the states stay valid (1 when valid).
    """

    def check_motion(self, a: np.ndarray, b: np.ndarray) -> tuple[bool, float]: ...


@runtime_checkable
class Extender(Protocol):
    """How the RRT grows an edge: ``extend(payload, a, b) -> (t, payload_t)``.

    The fraction ``t`` in [0, 1] of the motion a -> b that becomes an edge, and what the edge
    carries to its end: nothing for rings, whose states are path-independent; the frictional
    contact state for solids, whose edges are simulated from their parent's state. An extender
    without payloads may also offer ``extend_many(a, b) -> (k,)``, the same fractions for many
    motions at once, bit for bit (:class:`BatchExtender`).
    """

    def extend(self, payload: Any, a: np.ndarray, b: np.ndarray) -> tuple[float, Any]: ...


@runtime_checkable
class BatchExtender(Extender, Protocol):
    def extend_many(self, a: np.ndarray, b: np.ndarray) -> np.ndarray: ...


#: ``valid(a, b) -> bool``: whether the straight motion a -> b is valid.
SegmentTest = Callable[[np.ndarray, np.ndarray], bool]


@runtime_checkable
class PathSimplifier(Protocol):
    """Removes turns: ``simplifier(states, valid) -> indices`` of the states kept, first and last
    included, in order (:func:`~fingerlift.planning.postprocess.minimum_turns`,
    :func:`~fingerlift.planning.postprocess.sequential_drop`)."""

    def __call__(self, states: np.ndarray, valid: SegmentTest) -> list[int]: ...


def sampling_box(goal: np.ndarray, scale: float) -> tuple[np.ndarray, np.ndarray]:
    """The box every backend samples: centred on the midpoint of start (0) and goal, half-width
    ``scale`` |goal| along every axis (units of the state space).

    Returns
    -------
    lo, hi : ndarrays shaped like ``goal``
    """
    goal = np.asarray(goal, float)
    half = scale * float(np.linalg.norm(goal))
    return goal / 2 - half, goal / 2 + half

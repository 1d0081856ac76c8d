"""An edge of a path followed under geometrically exact mechanics: adaptive continuation
along the straight finger motion, with the cone margins checked at every accepted state."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..fem.exact_ring import ExactGrasp, ExactState

#: Adaptive continuation along an edge: the largest error (degrees) allowed between a state's
#: cone margins and their linear prediction from the two states before it.
PREDICTION_TOL_DEG = 0.05
#: Smallest step, as a fraction of the edge.
MIN_STEP = 1.0 / 4096


@dataclass
class EdgeCheck:
    """An edge Psi(t) = a + t (b - a) followed under exact mechanics.

    Attributes
    ----------
    valid : bool
        Every accepted state keeps both forces in their narrowed cones (margins >= -1e-6 deg)
        and the table pushes (by construction of the unilateral solve).
    t_exit : float
        The first accepted t with a margin below zero (1.0 when valid).
    states : list of ExactState
        The accepted states, t > 0, in order.
    ts : list of float
    """

    valid: bool
    t_exit: float
    states: list
    ts: list


def _margins_deg(state: ExactState, k: float, floor: float) -> np.ndarray | None:
    f, a = state.finger_forces, state.normals
    if np.linalg.norm(f, axis=1).min() <= floor:
        return None
    th = np.abs(np.arctan2(f[:, 0] * a[:, 1] - f[:, 1] * a[:, 0], (f * a).sum(axis=1)))
    return np.degrees(math.atan(k) - th)


def check_edge(grasp: ExactGrasp, space, a, b, start: ExactState, h0: float = 0.05,
               tol_deg: float = PREDICTION_TOL_DEG) -> EdgeCheck:
    """Follow the edge from ``a`` (where ``start`` is the equilibrium) to ``b`` by adaptive continuation.

    Each step from t to t + h is accepted when the computed cone margins differ from their
    linear extrapolation through the last two accepted states by at most ``tol_deg`` (then the
    step may double); otherwise h is halved (down to MIN_STEP). What this guarantees: every
    accepted state is an exact equilibrium (Newton to 1e-9 W) whose margins are evaluated
    exactly; between accepted states the margins are estimated to stay within ``tol_deg`` of
    the straight line through their end values (a local second-difference estimate of the
    margins' curvature, not a bound: a margin dip narrower than the step can escape it).
    """
    a, b = np.asarray(a, float), np.asarray(b, float)
    k, floor = space.kappa * space.mu, 1e-9 * space.weight
    t, h, state = 0.0, h0, start
    hist = []  # (t, margins) of the last accepted states
    m0 = _margins_deg(start, k, floor)
    if m0 is not None:
        hist.append((0.0, m0))
    states, ts = [], []
    while t < 1.0 - 1e-12:
        h = min(h, 1.0 - t)
        trial = grasp.solve(a + (t + h) * (b - a), state)
        m = _margins_deg(trial, k, floor)
        if m is not None and len(hist) >= 2 and h > MIN_STEP:
            (t1, m1), (t2, m2) = hist[-2], hist[-1]
            pred = m2 + (m2 - m1) * (t + h - t2) / (t2 - t1)
            if np.abs(pred - m).max() > tol_deg:
                h *= 0.5
                continue
            grow = np.abs(pred - m).max() < 0.25 * tol_deg
        else:
            grow = False
        t, state = t + h, trial
        states.append(state)
        ts.append(t)
        if m is not None:
            hist.append((t, m))
            if m.min() < -1e-6:
                return EdgeCheck(False, t, states, ts)
        if grow:
            h *= 2.0
    return EdgeCheck(True, 1.0, states, ts)

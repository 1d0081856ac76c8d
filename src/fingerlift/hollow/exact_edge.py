"""An edge of a path followed under geometrically exact mechanics: adaptive continuation along
the straight finger motion Psi(t) = a + t (b - a), t in [0, 1], whose step keeps the error of
the predicted constraint values below a stated tolerance.

The constraint values of a state are the two narrowed-cone margins (eq. 14 with the deformed
normals of eq. 15)

    m_i = atan(kappa mu) - |theta_i|   (rad),   theta_i = angle(f_i, N_i),

and the two support forces lambda_j >= 0 (N; zero at a released support; with every node on the
table, ``[mechanics] table = "nodes"``, the table force of every node but the fingers, zero off
the table: a node touching down or leaving bends its force's curve, and the step is halved
until the prediction error is within the tolerance again). At an accepted state
the tangent of the equilibrium path (:meth:`~fingerlift.fem.exact_grasp.ExactGrasp.rates`, the
linearization of the exact equations there, the active contact set held) gives their rates
m_i', lambda_j'. A step from t to t + h is accepted when the corrected (Newton) values at t + h
differ from the first-order predictions m_i + h m_i', lambda_j + h lambda_j' by at most
``angle_tol`` (rad) and ``force_rtol`` W; otherwise h is halved, down to ``MIN_STEP``. A step
whose error is below a quarter of the tolerance lets the next one double (up to ``MAX_STEP``).

What it guarantees
    * every accepted state is an exact equilibrium (Newton, residual below 1e-9 of the weight)
      with pushing supports (the unilateral solve releases a pulling one) and both finger
      forces inside their narrowed cones (margins >= -CONE_TOL_DEG); with every node on the
      table (:func:`~fingerlift.fem.exact_grasp.exact_table_grasp`) the "supports" are every
      node but the fingers: no table force pulls (below -PULL_RTOL of the weight), no table node
      is below the table by more than GAP_RTOL of the size (the solve's active-set loop puts a
      sinking node back), and the finger nodes are not below it by more than FINGER_GAP_RTOL;
    * on every step (but those forced at ``MIN_STEP``, which are counted in
      :attr:`EdgeCheck.unresolved`) the tangent prediction from the step's start is within the
      tolerances of the computed values at its end;
    * the quadratic through each margin's start value, start rate and end value stays inside
      the cone over the whole step (checked at its interior minimum).

What it does not guarantee
    the margins between accepted states. The quadratic is the true curve only if the
    margin's second derivative is constant over the step; a dip that leaves and re-enters
    the cone within one step, and is too narrow to spoil the end prediction, can escape. The
    step bound makes that dip of the order of ``angle_tol`` at most when the second derivative
    varies little over a step (the quadratic's deviation from the chord is at most a quarter
    of the prediction error), which is an estimate, not a bound.

From a state without finger force (the rest state) the margins are the limits along the motion
(the directions of the force rates), predicted as constant over the first step.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..fem.exact_grasp import ExactGrasp, ExactState

#: Largest error (rad) allowed between a cone margin's tangent prediction and its computed value.
ANGLE_TOL = math.radians(0.05)
#: Largest error allowed between a support force's tangent prediction and its computed value,
#: as a fraction of the weight.
FORCE_RTOL = 1e-3
#: Smallest step, as a fraction of the edge.
MIN_STEP = 1.0 / 4096
#: Largest step, as a fraction of the edge.
MAX_STEP = 0.25
#: A margin above -CONE_TOL_DEG degrees counts as inside the cone (round-off of an active cone).
CONE_TOL_DEG = 1e-6
#: Forces below this fraction of the weight have no direction.
ZERO_FORCE_RTOL = 1e-9
#: Every node on the table: a finger node below the table by more than this fraction of the size fails.
FINGER_GAP_RTOL = 1e-9


@dataclass
class EdgeCheck:
    """An edge Psi(t) = a + t (b - a) followed under exact mechanics.

    Attributes
    ----------
    valid : bool
        Every accepted state and step passes (see the module docstring).
    t_exit : float
        The end of the first step that fails (1.0 when valid; 0.0 when the motion leaves a cone at
        once: a margin of the start state, or from rest its limit along the motion, is negative).
    states : list of ExactState
        The accepted states, t > 0, in order (the failing one last when invalid).
    ts : list of float
    t_valid : float
        The last t whose state and step passed (0 when the first step fails).
    last_valid : ExactState
        The state at ``t_valid`` (the start state when the first step fails).
    unresolved : int
        Steps accepted at MIN_STEP although their prediction error exceeded the tolerance.
    solves : int
        Equilibria computed (accepted and rejected steps).
    """

    valid: bool
    t_exit: float
    states: list
    ts: list
    t_valid: float = 0.0
    last_valid: ExactState | None = None
    unresolved: int = 0
    solves: int = 0
    margins: list = field(default_factory=list, repr=False)  # (2,) rad per accepted state


def _margin_and_rate(f, df, a, da, limit: float, floor: float):
    """Margin (rad) of one finger and its rate: atan(k) - |theta|, theta = atan2(f x a, f . a).

    Without force (|f| <= floor) the margin is its limit along the motion, the angle of the force
    rate df, with rate 0; None when the force rate vanishes too."""
    if math.hypot(f[0], f[1]) <= floor:
        if math.hypot(df[0], df[1]) <= floor:
            return None, 0.0
        th = math.atan2(df[0] * a[1] - df[1] * a[0], df[0] * a[0] + df[1] * a[1])
        return limit - abs(th), 0.0
    c = f[0] * a[1] - f[1] * a[0]
    d = f[0] * a[0] + f[1] * a[1]
    dc = df[0] * a[1] + f[0] * da[1] - df[1] * a[0] - f[1] * da[0]
    dd = df[0] * a[0] + f[0] * da[0] + df[1] * a[1] + f[1] * da[1]
    th = math.atan2(c, d)
    dth = (d * dc - c * dd) / (c * c + d * d)
    return limit - abs(th), -math.copysign(1.0, th) * dth


def constraint_values(grasp: ExactGrasp, state: ExactState, dpsi, space):
    """The constraint values of ``state`` and their rates along the finger motion ``dpsi``.

    Returns
    -------
    margins : (2,) ndarray
        Narrowed-cone margins (rad); NaN for a finger without force and force rate.
    dmargins : (2,) ndarray
        Their rates (rad per unit of the motion).
    supports : (2,) ndarray
        Support forces (N).
    dsupports : (2,) ndarray
        Their rates (N per unit).
    """
    r = grasp.rates(state, dpsi)
    limit, floor = math.atan(space.kappa * space.mu), ZERO_FORCE_RTOL * space.weight
    m, dm = np.full(2, np.nan), np.zeros(2)
    for i in range(2):
        v, dv = _margin_and_rate(state.finger_forces[i], r["finger_forces"][i], state.normals[i], r["normals"][i],
                                 limit, floor)
        if v is not None:
            m[i], dm[i] = v, dv
    return m, dm, state.support_forces.copy(), r["support_forces"]


def _margins(state: ExactState, limit: float, floor: float) -> np.ndarray:
    f, a = state.finger_forces, state.normals
    th = np.abs(np.arctan2(f[:, 0] * a[:, 1] - f[:, 1] * a[:, 0], (f * a).sum(axis=1)))
    out = limit - th
    out[np.linalg.norm(f, axis=1) <= floor] = np.nan
    return out


def _step_minimum(m0, dm0, m1, h) -> np.ndarray:
    """The least value over [0, h] of the quadratic q(s) = m0 + dm0 s + c s^2 through m(h) = m1
    (per finger; NaN where m0 or m1 is NaN). Two entries: scalar arithmetic, the same IEEE
    operations in the same order as the array expression it replaced."""
    out = np.empty(len(m0))
    for k in range(len(m0)):
        a, da, b = float(m0[k]), float(dm0[k]), float(m1[k])
        if math.isnan(a) or math.isnan(b):
            out[k] = math.nan
            continue
        c = (b - a - da * h) / (h * h)
        low = a if a < b else b
        if c > 0:
            s = -da / (2 * c)
            if 0 < s < h:
                vertex = a + da * s + c * s * s
                low = vertex if vertex < low else low
        out[k] = low
    return out


def check_edge(grasp: ExactGrasp, space, a, b, start: ExactState, h0: float = 0.05,
               angle_tol: float = ANGLE_TOL, force_rtol: float = FORCE_RTOL) -> EdgeCheck:
    """Follow the edge from ``a`` (where ``start`` is the equilibrium) to ``b`` (m) by adaptive
    continuation with tangent prediction (the module docstring states what it guarantees).

    Parameters
    ----------
    grasp : ExactGrasp
    space : HollowCSpace
        The placement (mu, kappa, weight).
    a, b : (4,) arrays
        The edge's end points (finger displacements from the exact rest state, m).
    start : ExactState
        The equilibrium at ``a``.
    h0 : float
        First step, as a fraction of the edge.
    angle_tol : float
        Largest prediction error of a cone margin (rad).
    force_rtol : float
        Largest prediction error of a support force, as a fraction of the weight.

    Returns
    -------
    EdgeCheck

    Raises
    ------
    ExactSolveError
        When Newton fails even at the smallest step.
    """
    a, b = np.asarray(a, float), np.asarray(b, float)
    d = b - a
    limit, floor = math.atan(space.kappa * space.mu), ZERO_FORCE_RTOL * space.weight
    tol_cone, ftol = math.radians(CONE_TOL_DEG), force_rtol * space.weight
    t, h, state = 0.0, min(h0, MAX_STEP), start
    table, fingers = len(grasp.supports) > 2, list(grasp.fingers)  # every node on the table: the fingers' heights too
    m0, dm0, s0, ds0 = constraint_values(grasp, state, d, space)
    out = EdgeCheck(True, 1.0, [], [], 0.0, start)
    if not np.any(d):
        return out
    if np.nanmin(np.concatenate([m0, [np.inf]])) < -tol_cone:  # leaves at once (from rest: the limit margins)
        out.valid, out.t_exit = False, 0.0
        return out
    while t < 1.0 - 1e-12:
        h = min(h, 1.0 - t)
        trial = grasp.solve(a + (t + h) * d, state)
        out.solves += 1
        m1 = _margins(trial, limit, floor)
        s1 = trial.support_forces
        both = ~np.isnan(m0) & ~np.isnan(m1)
        err_m = float(np.abs(m1 - (m0 + h * dm0))[both].max(initial=0.0)) / angle_tol
        err_s = float(np.abs(s1 - (s0 + h * ds0)).max()) / ftol
        ratio = max(err_m, err_s)
        if ratio > 1.0 and h > MIN_STEP * (1 + 1e-9):
            h = max(0.5 * h, MIN_STEP)
            continue
        if ratio > 1.0:
            out.unresolved += 1
        low = _step_minimum(m0, dm0, m1, h)[both] if both.any() else m1[~np.isnan(m1)]
        t += h
        out.states.append(trial)
        out.ts.append(t)
        out.margins.append(m1)
        if np.nanmin(np.concatenate([m1, [np.inf]])) < -tol_cone or (low.size and low.min() < -tol_cone):
            out.valid, out.t_exit = False, t
            return out
        if table and float(trial.positions[fingers, 1].min()) < -FINGER_GAP_RTOL * grasp.ring.size:
            out.valid, out.t_exit = False, t
            return out
        out.t_valid, out.last_valid = t, trial
        state = trial
        if t < 1.0 - 1e-12:
            m0, dm0, s0, ds0 = constraint_values(grasp, state, d, space)
        if ratio < 0.25:
            h = min(2.0 * h, MAX_STEP)
    return out

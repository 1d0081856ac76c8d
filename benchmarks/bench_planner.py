"""Measurements behind ``benchmarks/run.py``: plan latency, state and segment throughput, the
factorization floor, the solid plan, the sweep, and a stage breakdown and profile of one plan.

Every function returns plain dicts (JSON-ready). Timings are wall-clock seconds from
``time.perf_counter``; imports, scenario files and the first (warm-up) call are never timed.
Configurations that are compared are measured side by side, interleaved seed by seed, in one run.
"""

from __future__ import annotations

import cProfile
import importlib
import io
import pstats
import tempfile
import time
from pathlib import Path

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

import fingerlift as fl
from fingerlift.hollow.cspace import HollowCSpace
from fingerlift.hollow.goal import least_work_goal, straight_squeeze_goal
from fingerlift.hollow.motion import check_segment, segments_valid
from fingerlift.plan import plan

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"

#: (label, backend, algorithm) of the hollow planners compared.
PLANNERS = (("ours (RRT)", "rrt", "RRT"), ("OMPL RRT", "ompl", "RRT"), ("OMPL RRTConnect", "ompl", "RRTConnect"))


def stats(values) -> dict:
    """Median, min and max of a sequence (empty: None)."""
    v = np.asarray(list(values), float)
    if v.size == 0:
        return {"median": None, "min": None, "max": None, "n": 0}
    return {"median": float(np.median(v)), "min": float(v.min()), "max": float(v.max()), "n": int(v.size)}


def hollow_examples() -> list[Path]:
    """The shipped hollow examples, the ellipse first."""
    paths = []
    for p in sorted(EXAMPLES.glob("*.toml")):
        try:
            if fl.load_scenario(p).kind == "hollow":
                paths.append(p)
        except fl.ScenarioError:
            continue
    paths.sort(key=lambda p: (p.name != "ellipse_hollow.toml", p.name))
    return paths


def ompl_available() -> bool:
    from fingerlift.hollow.ompl_backend import ompl_available as available

    return available()


# -- hollow plan latency --------------------------------------------------------------------
def plan_once(scenario, seed) -> dict:
    """One plan without replay (model, goals, straight check, planner, post-processing), timed."""
    t0 = time.perf_counter()
    res = plan(scenario, seed, do_replay=False)
    dt = time.perf_counter() - t0
    path = res.path
    return {"time": dt, "success": bool(res.feasible), "iterations": int(path.iterations) if path else 0,
            "segment_tests": int(path.segment_tests) if path else 0,
            "segments": len(path.path) - 1 if res.feasible else None,
            "stages": dict(res.timings)}


def hollow_latency(path: Path, seeds: int, planners=PLANNERS) -> dict:
    """Plan latency of each planner on one example over seeds 0..seeds-1, interleaved seed by seed."""
    base = fl.load_scenario(path)
    scenarios = {label: base.replace(planner={"backend": backend, "algorithm": alg}) for label, backend, alg in planners}
    for sc in scenarios.values():  # warm-up: first-call costs (imports inside plan, caches) are not timed
        plan_once(sc, 10**6)
    runs = {label: [] for label in scenarios}
    for seed in range(seeds):
        for label, sc in scenarios.items():
            runs[label].append(plan_once(sc, seed))
    out = {}
    for label, rs in runs.items():
        ok = [r for r in rs if r["success"]]
        out[label] = {
            "time": stats(r["time"] for r in rs),
            "iterations": stats(r["iterations"] for r in rs),
            "segment_tests": stats(r["segment_tests"] for r in rs),
            "segments": stats(r["segments"] for r in ok),
            "successes": len(ok), "seeds": len(rs),
            "stages": {k: stats(r["stages"].get(k, np.nan) for r in rs) for k in ("model", "goal", "plan")},
        }
    return {"example": path.name, "planners": out}


# -- throughput ------------------------------------------------------------------------------
def ellipse_space() -> tuple[HollowCSpace, np.ndarray]:
    sc = fl.load_scenario(EXAMPLES / "ellipse_hollow.toml")
    g = sc.grasp
    space = HollowCSpace.build(sc.build_object(), sc.finger_nodes, sc.support_nodes, g.friction)
    return space, least_work_goal(space).psi


def box_states(space, goal_psi, n: int, rng, scale: float = 1.5) -> np.ndarray:
    """``n`` states uniform in the planner's sampling box (Psi = U q)."""
    q_goal = space.U.T @ goal_psi
    r = scale * np.linalg.norm(q_goal)
    return rng.uniform(q_goal / 2 - r, q_goal / 2 + r, size=(n, 3)) @ space.U.T


def best_of(fn, repeats: int) -> list[float]:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return times


def throughput(n_states: int = 100_000, n_single: int = 2_000, repeats: int = 7) -> dict:
    """States per second of ``is_valid`` (batched) and segments per second of the exact test."""
    space, goal = ellipse_space()
    rng = np.random.default_rng(0)
    psi = box_states(space, goal, n_states, rng)
    a, b = psi, box_states(space, goal, n_states, rng)
    space.is_valid(psi[:10]), segments_valid(space, a[:10], b[:10])  # warm-up
    t_states = stats(best_of(lambda: space.is_valid(psi), repeats))
    t_batch = stats(best_of(lambda: segments_valid(space, a, b), repeats))
    sa, sb = a[:n_single], b[:n_single]

    def singles():
        for x, y in zip(sa, sb):
            check_segment(space, x, y)

    t_single = stats(best_of(singles, max(3, repeats // 2)))
    # the planner's own test (planning coordinates, plain floats): HollowMotionValidator.extend
    from fingerlift.hollow.planner import HollowMotionValidator

    validator = HollowMotionValidator(space)
    qa, qb = (sa @ space.U).tolist(), (sb @ space.U).tolist()

    def fractions():
        for x, y in zip(qa, qb):
            validator.extend(None, x, y)

    t_fraction = stats(best_of(fractions, max(3, repeats // 2)))
    fraction_valid = float(np.mean(space.is_valid(psi)))
    return {
        "states": n_states, "state_valid_fraction": fraction_valid,
        "is_valid_batched_per_s": n_states / t_states["median"], "is_valid_batched_time": t_states,
        "segments_valid_batched_per_s": n_states / t_batch["median"], "segments_valid_batched_time": t_batch,
        "single_segments": n_single,
        "check_segment_single_per_s": n_single / t_single["median"], "check_segment_single_time": t_single,
        "extend_single_us": 1e6 * t_fraction["median"] / n_single,
    }


# -- the floor -------------------------------------------------------------------------------
def factorization_floor(path: Path = EXAMPLES / "ellipse_hollow.toml", repeats: int = 51) -> dict:
    """One sparse LU of the object's K, the supports' y and one x gauge removed, and one solve of G."""
    sc = fl.load_scenario(path)
    obj = sc.build_object()
    K, G = sp.csr_matrix(obj.stiffness()), obj.gravity()
    s1, s2 = sc.support_nodes
    fixed = np.array([2 * s1 + 1, 2 * s2 + 1, 2 * s1])
    free = np.setdiff1d(np.arange(K.shape[0]), fixed)
    K_ff = K[free][:, free].tocsc()
    g = G[free]
    spla.splu(K_ff).solve(g)  # warm-up
    times = best_of(lambda: spla.splu(K_ff).solve(g), repeats)
    return {"example": path.name, "dofs": int(K_ff.shape[0]), "nnz": int(K_ff.nnz), "time": stats(times)}


# -- solid and sweep (other engineers' modules: measured only when present) -------------------
def solid_plan(seeds: int) -> dict:
    """The solid example's plan, per plan and per event, if ``fingerlift.solid.plan.plan_solid`` exists.

    Per event is the whole plan's time divided by the contact events it simulated (the result's
    ``stats["events"]``, when reported): the cost of the event-driven simulation per event,
    everything else of the plan included.
    """
    try:
        mod = importlib.import_module("fingerlift.solid.plan")
        plan_solid = getattr(mod, "plan_solid")
    except (ImportError, AttributeError) as exc:
        return {"available": False, "why": f"{exc.__class__.__name__}: {exc}"}
    path = EXAMPLES / "ellipse_solid.toml"
    sc = fl.load_scenario(path)
    times, events, counts, ok = [], [], [], 0
    try:
        plan_solid(sc, seed=10**6)  # warm-up
        for seed in range(seeds):
            t0 = time.perf_counter()
            res = plan_solid(sc, seed=seed)
            times.append(time.perf_counter() - t0)
            ok += bool(getattr(res, "feasible", False))
            n_ev = _event_count(res)
            if n_ev:
                events.append(times[-1] / n_ev)
                counts.append(n_ev)
    except Exception as exc:  # another engineer's module in progress: report, do not crash the run
        return {"available": True, "error": f"{exc.__class__.__name__}: {exc}", "example": path.name}
    return {"available": True, "example": path.name, "time": stats(times), "successes": ok, "seeds": len(times),
            "per_event": stats(events) if events else None, "events": stats(counts) if counts else None}


def _event_count(res) -> int | None:
    """Events simulated by a solid plan, when its result reports them (an int ``events`` somewhere)."""
    for owner in (res, getattr(res, "path", None), getattr(res, "stats", None)):
        if owner is None:
            continue
        n = owner.get("events") if isinstance(owner, dict) else getattr(owner, "events", None)
        if isinstance(n, (int, np.integer)) and n > 0:
            return int(n)
    timings = getattr(res, "timings", None)
    if isinstance(timings, dict) and isinstance(timings.get("events"), (int, np.integer)):
        return int(timings["events"]) or None
    return None


def sweep_rate(stride: int, trials: int = 1, max_iterations: int | None = 2000,
               path: Path = EXAMPLES / "ellipse_hollow.toml") -> dict:
    """Placements per second of ``fingerlift.sweep.run_sweep`` (one worker), if the module exists.

    A trial that finds no path runs the whole iteration budget, so the rate is dominated by the
    failing placements and scales about as 1 / ``max_iterations``; the budget is lowered from
    the default 20,000 to keep the benchmark short (None keeps the scenario's). The store's
    per-trial seconds are split into planned and failed trials.
    """
    try:
        sweep = importlib.import_module("fingerlift.sweep")
        run_sweep, SweepOptions = sweep.run_sweep, sweep.SweepOptions
    except (ImportError, AttributeError) as exc:
        return {"available": False, "why": f"{exc.__class__.__name__}: {exc}"}
    sc = fl.load_scenario(path)
    if max_iterations is not None:
        sc = sc.replace(planner={"max_iterations": max_iterations})
    out = {"available": True, "example": path.name, "stride": stride, "trials": trials,
           "max_iterations": sc.spec.planner.max_iterations}
    try:
        pairs = len(sweep.placements(sc, stride)) if hasattr(sweep, "placements") else None
        with tempfile.TemporaryDirectory() as tmp:
            store = Path(tmp) / "bench.sqlite"
            t0 = time.perf_counter()
            summary = run_sweep(sc, store, SweepOptions(stride=stride, trials=trials), workers=1)
            dt = time.perf_counter() - t0
            out.update(_store_split(store))
    except Exception as exc:
        return {**out, "error": f"{exc.__class__.__name__}: {exc}"}
    return {**out, "placements": pairs, "time": dt, "placements_per_s": (pairs / dt) if pairs else None,
            "summary": str(summary)}


def _store_split(store: Path) -> dict:
    """Trials and their median seconds, planned vs not, from a sweep store (if it has those columns)."""
    import sqlite3

    con = sqlite3.connect(str(store))
    try:
        cols = {r[1] for r in con.execute("pragma table_info(results)")}
        if not {"planned", "seconds"} <= cols:
            return {}
        split = {}
        for flag, name in ((1, "planned"), (0, "failed")):
            secs = [r[0] for r in con.execute("select seconds from results where planned = ?", (flag,))]
            split[name] = {"trials": len(secs), "seconds": stats(secs), "total": float(np.sum(secs)) if secs else 0.0}
        return {"trials_split": split}
    finally:
        con.close()


# -- where the time goes ---------------------------------------------------------------------
def breakdown(path: Path = EXAMPLES / "ellipse_hollow.toml", seeds: int = 30) -> dict:
    """Median time of each stage of one hollow plan, measured through the public functions.

    The stages are those of :func:`fingerlift.plan.plan` with ``do_replay=False``: building the
    reduced model (assembly of K and G, rest state, condensation), the two goals, the straight
    segment and the planner with its post-processing. Summed they are one plan.
    """
    from fingerlift.fem.mechanics import Condensation
    from fingerlift.fem.rest import ring_rest
    from fingerlift.hollow.cspace import PreparedRing
    from fingerlift.hollow.planner import plan_path

    sc = fl.load_scenario(path)
    obj = sc.build_object()
    g = sc.grasp
    f1, f2 = sc.finger_nodes
    s1, s2 = sc.support_nodes
    dofs = np.array([2 * f1, 2 * f1 + 1, 2 * f2, 2 * f2 + 1, 2 * s1 + 1, 2 * s2 + 1])
    rows = {k: [] for k in ("assemble K, G", "rest state (splu)", "condensation (splu, solves)",
                            "C-space build (total)", "least-work goal", "straight-squeeze goal",
                            "straight segment", "planner + post-processing", "plan() total")}
    for seed in range(seeds + 1):
        t = {}
        t0 = time.perf_counter(); K, G = obj.stiffness(), obj.gravity(); t["assemble K, G"] = time.perf_counter() - t0
        t0 = time.perf_counter(); ring_rest(K, G, sc.support_nodes); t["rest state (splu)"] = time.perf_counter() - t0
        t0 = time.perf_counter(); Condensation.of(K, G, dofs); t["condensation (splu, solves)"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        space = HollowCSpace.build(obj, sc.finger_nodes, sc.support_nodes, g.friction, prepared=PreparedRing.of(obj, sc.support_nodes))
        t["C-space build (total)"] = time.perf_counter() - t0
        t0 = time.perf_counter(); goal = least_work_goal(space); t["least-work goal"] = time.perf_counter() - t0
        t0 = time.perf_counter(); straight_squeeze_goal(space); t["straight-squeeze goal"] = time.perf_counter() - t0
        t0 = time.perf_counter(); check_segment(space, np.zeros(4), goal.psi); t["straight segment"] = time.perf_counter() - t0
        t0 = time.perf_counter(); plan_path(space, goal.psi, sc.spec.planner, np.random.default_rng(seed))
        t["planner + post-processing"] = time.perf_counter() - t0
        t0 = time.perf_counter(); plan(sc, seed, do_replay=False); t["plan() total"] = time.perf_counter() - t0
        if seed:  # the first round is a warm-up
            for k, v in t.items():
                rows[k].append(v)
    return {"example": path.name, "stages": {k: stats(v) for k, v in rows.items()}}


def profile(path: Path = EXAMPLES / "ellipse_hollow.toml", plans: int = 200, top: int = 25, backend: str = "rrt",
            algorithm: str = "RRT") -> str:
    """cProfile of ``plans`` hollow plans (no replay), the ``top`` functions by internal and cumulative time."""
    sc = fl.load_scenario(path).replace(planner={"backend": backend, "algorithm": algorithm})
    plan(sc, 10**6, do_replay=False)
    prof = cProfile.Profile()
    prof.enable()
    for seed in range(plans):
        plan(sc, seed, do_replay=False)
    prof.disable()
    buf = io.StringIO()
    st = pstats.Stats(prof, stream=buf).strip_dirs()
    st.sort_stats("tottime").print_stats(top)
    st.sort_stats("cumulative").print_stats(top)
    return buf.getvalue()


# -- prototypes of the suggested optimizations (measured, checked against the core; not used by fingerlift) --
_IU = np.triu_indices(4)  # the 10 products psi_i psi_j, i <= j


class QuadraticConstraints:
    """Prototype: the eight constraints of a :class:`HollowCSpace` as precomputed quadratic forms.

    Every constraint is g_j(Psi) = Psi^T Q_j Psi + b_j . Psi + c_j (the finger force R_k Psi is
    linear and the normal n_k + L_k Psi affine, so a.f and f x a are quadratic; the support
    forces are affine). With the 10 products Psi_i Psi_j (i <= j) as features, a batch of states
    is one (N, 14) x (14, 8) matrix product, and a segment's coefficients (c0, c1, c2) are
    g(a), the polarized products of a and d, and g(d) without its affine part.
    """

    def __init__(self, space: HollowCSpace):
        Jm = np.array([[0.0, 1.0], [-1.0, 0.0]])  # f x a = f^T Jm a
        quads, lins, consts = [], [], []
        forms = []  # (Q, b) of a.f and f x a per finger
        for k in range(2):
            R, n, L = space.R[k], space.n[k], space.L[k]
            forms.append(((L.T @ R), R.T @ n))  # a.f = n^T R Psi + Psi^T L^T R Psi
            forms.append(((R.T @ Jm @ L), R.T @ Jm @ n))  # f x a = Psi^T R^T Jm n + Psi^T R^T Jm L Psi
        kk = space.k
        for k in range(2):
            (Qd, bd), (Qx, bx) = forms[2 * k], forms[2 * k + 1]
            s = space.normal_scale[k] * space.weight
            for Q, b in ((kk * Qd - Qx, kk * bd - bx), (kk * Qd + Qx, kk * bd + bx), (Qd, bd)):
                quads.append(Q / s)
                lins.append(b / s)
                consts.append(0.0)
        for i in range(2):
            quads.append(np.zeros((4, 4)))
            lins.append(space.C2[i] / space.weight)
            consts.append(space.J[i] / space.weight)
        self.M = self._weights(quads, lins)  # (14, 8)
        self.c = np.array(consts)
        # the sampler's quantities: a.f, f x a per finger, then the support forces (N)
        self.M_vuln = self._weights([forms[0][0], forms[1][0], forms[2][0], forms[3][0], np.zeros((4, 4)), np.zeros((4, 4))],
                                    [forms[0][1], forms[1][1], forms[2][1], forms[3][1], space.C2[0], space.C2[1]])
        self.c_vuln = np.array([0.0, 0.0, 0.0, 0.0, space.J[0], space.J[1]])
        self.rtol = space.rtol
        self.theta_mu = np.arctan(space.mu)
        # the same forms as tensors, for single segments: g_j = Psi^T T_j Psi + B_j . Psi + c_j
        self.T = np.array([0.5 * (Q + Q.T) for Q in quads])
        self.T2 = self.T.reshape(32, 4)
        self.B = np.array(lins)

    @staticmethod
    def _weights(quads, lins) -> np.ndarray:
        W = np.zeros((14, len(quads)))
        for j, (Q, b) in enumerate(zip(quads, lins)):
            S = 0.5 * (Q + Q.T)
            W[:10, j] = np.where(_IU[0] == _IU[1], 1.0, 2.0) * S[_IU]
            W[10:, j] = b
        return W

    @staticmethod
    def features(psi: np.ndarray) -> np.ndarray:
        psi = np.asarray(psi, float)
        return np.concatenate([psi[..., _IU[0]] * psi[..., _IU[1]], psi], axis=-1)

    def constraints(self, psi: np.ndarray) -> np.ndarray:
        return self.features(psi) @ self.M + self.c

    def is_valid(self, psi: np.ndarray) -> np.ndarray:
        return self.constraints(psi).min(axis=-1) >= -self.rtol

    def polynomials(self, a: np.ndarray, d: np.ndarray) -> np.ndarray:
        """(..., 8, 3) like :meth:`HollowCSpace.constraint_polynomials`."""
        a, d = np.broadcast_arrays(np.asarray(a, float), np.asarray(d, float))
        i, j = _IU
        mixed = np.concatenate([a[..., i] * d[..., j] + a[..., j] * d[..., i], d], axis=-1)
        quad_d = np.concatenate([d[..., i] * d[..., j], np.zeros_like(d)], axis=-1)
        c0 = self.constraints(a)
        return np.stack([c0, mixed @ self.M, quad_d @ self.M], axis=-1)

    def segment_valid(self, a: np.ndarray, b: np.ndarray) -> bool:
        """The exact segment test, yes/no only (no exit parameter, which ``valid`` callers never use).

        Three small products give the (8, 3) coefficients; the minimum over [0, 1] of each
        quadratic is then decided in plain Python, stopping at the first violated constraint.
        """
        a = np.asarray(a, float)
        d = np.asarray(b, float) - a
        Qa = (self.T2 @ a).reshape(8, 4)
        r = -self.rtol
        c0 = (Qa @ a + self.B @ a + self.c).tolist()
        c1 = (2.0 * (Qa @ d) + self.B @ d).tolist()
        c2 = ((self.T2 @ d).reshape(8, 4) @ d).tolist()
        for x0, x1, x2 in zip(c0, c1, c2):
            if x0 < r or x0 + x1 + x2 < r:
                return False
            if x2 > 0 and 0 < -x1 < 2 * x2 and x0 - x1 * x1 / (4 * x2) < r:
                return False
        return True

    def sampler_weight(self, psi: np.ndarray, mean: float, sigma: float) -> np.ndarray:
        """What :meth:`VulnerabilitySampler.weight` computes, from the same feature product."""
        v = self.features(psi) @ self.M_vuln + self.c_vuln
        dot, crs, sup = v[..., [0, 2]], v[..., [1, 3]], v[..., 4:]
        D = np.abs(np.arctan2(crs, dot)) / self.theta_mu
        inside = (D <= 1.0).all(axis=-1) & (dot >= 0).all(axis=-1) & (sup >= 0).all(axis=-1)
        return np.where(inside, np.exp(-np.sum((D - mean) ** 2, axis=-1) / (2 * sigma**2)), 0.0)


def minimize_vectorized(poly: np.ndarray, w: np.ndarray, rtol: float):
    """Prototype of :func:`fingerlift.hollow.goal._minimize` with every candidate and gap tested in one product."""
    c0, c1, c2 = poly[:, 0], poly[:, 1], poly[:, 2]
    scale = np.max(np.abs(poly), axis=1)
    quad = np.abs(c2) > 1e-13 * scale
    lin = ~quad & (np.abs(c1) > 1e-13 * scale)
    disc = c1 * c1 - 4 * c2 * c0
    ok = quad & (disc >= 0)
    q = -0.5 * (c1 + np.copysign(np.sqrt(np.where(ok, disc, 0.0)), c1))
    with np.errstate(divide="ignore", invalid="ignore"):
        roots = np.concatenate([(q / c2)[ok], (c0 / q)[ok & (q != 0)], (-c0 / c1)[lin]])
    roots = np.unique(roots[np.isfinite(roots)])

    def values(b):  # (len(b), m)
        b = np.asarray(b, float)[:, None]
        return c0 + b * (c1 + b * c2)

    cands = np.concatenate([[-w[1] / (2 * w[2])], roots])
    feasible = cands[np.all(values(cands) >= -rtol, axis=1)]
    far = max([1.0] + list(np.abs(roots))) * 1e3
    edges = np.concatenate([[-np.inf], roots, [np.inf]])
    lo, hi = edges[:-1], edges[1:]
    mid = np.where(np.isfinite(lo) & np.isfinite(hi), 0.5 * (lo + hi),
                   np.where(np.isfinite(hi), hi - far, np.where(np.isfinite(lo), lo + far, 0.0)))
    good = np.all(values(mid) >= -rtol, axis=1)
    intervals = []
    for a, b, g in zip(lo, hi, good):
        if g:
            if intervals and intervals[-1][1] == a:
                intervals[-1] = (intervals[-1][0], b)
            else:
                intervals.append((a, b))
    if len(feasible) == 0:
        return None, intervals
    work = w[0] + feasible * (w[1] + feasible * w[2])
    return float(feasible[int(np.argmin(work))]), intervals


def reduced_submatrix(K: sp.csr_matrix, free: np.ndarray) -> sp.csc_matrix:
    """Prototype: K[free][:, free] by renumbering the COO triplets (no scipy fancy indexing)."""
    coo = K.tocoo()
    new = np.full(K.shape[0], -1)
    new[free] = np.arange(len(free))
    r, c = new[coo.row], new[coo.col]
    keep = (r >= 0) & (c >= 0)
    return sp.csc_matrix((coo.data[keep], (r[keep], c[keep])), shape=(len(free), len(free)))


def one_factorization_model(K, G, fingers, supports):
    """Prototype: the rest state and the six-dof condensation from ONE sparse LU.

    Condense onto the six contact dofs plus the x gauge of the first support (7 dofs): the rest
    state is the 4 x 4 solve that zeroes the finger forces with the supports' y and the gauge at
    zero; the six-dof reduced stiffness is the Schur complement that frees the gauge again.
    Returns (rest displacement (n, 2), C (6, 6), J (2,), S (2n, 4)) as HollowCSpace.build has them.
    """
    f1, f2 = fingers
    s1, s2 = supports
    dofs = np.array([2 * f1, 2 * f1 + 1, 2 * f2, 2 * f2 + 1, 2 * s1 + 1, 2 * s2 + 1, 2 * s1])
    K = sp.csr_matrix(K)
    N = K.shape[0]
    free = np.setdiff1d(np.arange(N), dofs)
    K_ii = reduced_submatrix(K, free)
    K_ic = K[free][:, dofs].toarray()
    lu = spla.splu(K_ii)
    XG = lu.solve(np.column_stack([K_ic, G[free]]))
    X, g = XG[:, :7], XG[:, 7]
    K_cc = K[dofs][:, dofs].toarray()
    C7 = K_cc - K_ic.T @ X
    C7 = 0.5 * (C7 + C7.T)
    F0 = K_ic.T @ g - G[dofs]
    # rest: finger forces zero, supports' y and the gauge held at zero
    u_c = np.zeros(7)
    u_c[:4] = np.linalg.solve(C7[:4, :4], -F0[:4])
    u = np.empty(N)
    u[dofs] = u_c
    u[free] = g - X @ u_c
    F_rest = C7 @ u_c + F0
    # six-dof condensation: the gauge is load-free again (Schur complement)
    e = C7[:6, 6] / C7[6, 6]
    C6 = C7[:6, :6] - np.outer(e, C7[6, :6])
    # response to Psi with the supports' y held: the gauge follows, the free dofs follow both
    S = np.zeros((N, 4))
    gauge = -C7[6, :4] / C7[6, 6]
    uc_resp = np.vstack([np.eye(4), np.zeros((2, 4)), gauge[None, :]])  # (7, 4)
    S[dofs] = uc_resp
    S[free] = -X @ uc_resp
    return u.reshape(-1, 2), 0.5 * (C6 + C6.T), F_rest[4:6].copy(), S


def paired(ref, new, repeats: int) -> tuple[float, float]:
    """Median times of ``ref()`` and ``new()``, run alternately so that machine noise hits both alike."""
    a, b = [], []
    for _ in range(repeats):
        t0 = time.perf_counter()
        ref()
        a.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        new()
        b.append(time.perf_counter() - t0)
    return float(np.median(a)), float(np.median(b))


def prototypes(repeats: int = 7) -> dict:
    """Each prototype against the core function it would replace: agreement and median times."""
    from fingerlift.hollow import goal as goal_mod
    from fingerlift.hollow.cspace import PreparedRing
    from fingerlift.hollow.planner import VulnerabilitySampler

    space, goal_psi = ellipse_space()
    fast = QuadraticConstraints(space)
    rng = np.random.default_rng(1)
    psi = box_states(space, goal_psi, 100_000, rng)
    other = box_states(space, goal_psi, 100_000, rng)
    out = {}
    # constraints, batched
    ref, new = space.constraints(psi), fast.constraints(psi)
    out["constraints_max_abs_diff"] = float(np.max(np.abs(ref - new)))
    out["is_valid_agree"] = float(np.mean(space.is_valid(psi) == fast.is_valid(psi)))
    t_ref, t_new = paired(lambda: space.is_valid(psi), lambda: fast.is_valid(psi), repeats)
    out["is_valid_per_s"] = {"core": len(psi) / t_ref, "prototype": len(psi) / t_new, "speedup": t_ref / t_new}
    # polynomials, batched and single
    d = other - psi
    out["polynomials_max_abs_diff"] = float(np.max(np.abs(space.constraint_polynomials(psi[:1000], d[:1000]) -
                                                          fast.polynomials(psi[:1000], d[:1000]))))
    from fingerlift.hollow.motion import quadratic_min_01

    t_ref, t_new = paired(lambda: segments_valid(space, psi, other),
                          lambda: np.all(quadratic_min_01(fast.polynomials(psi, d)) >= -space.rtol, axis=-1), repeats)
    out["segments_valid_batched_per_s"] = {"core": len(psi) / t_ref, "prototype": len(psi) / t_new, "speedup": t_ref / t_new}
    n1 = 1000
    agree = np.mean([check_segment(space, psi[i], other[i]).valid == fast.segment_valid(psi[i], other[i]) for i in range(n1)])
    out["segment_valid_agree"] = float(agree)

    def core_single():
        for i in range(n1):
            check_segment(space, psi[i], other[i]).valid

    def new_single():
        for i in range(n1):
            fast.segment_valid(psi[i], other[i])

    t_ref, t_new = paired(core_single, new_single, 3)
    out["segment_single_us"] = {"core": 1e6 * t_ref / n1, "prototype": 1e6 * t_new / n1, "speedup": t_ref / t_new}
    # the sampler's weight on its batches of 32
    q_goal = space.U.T @ goal_psi
    sampler = VulnerabilitySampler(space, q_goal, 1.5, 0.5, 0.0)
    batches = [psi[32 * k: 32 * k + 32] for k in range(300)]
    out["sampler_weight_max_abs_diff"] = float(max(np.max(np.abs(sampler.weight(b) - fast.sampler_weight(b, 0.0, 0.5)))
                                                   for b in batches))
    t_ref, t_new = paired(lambda: [sampler.weight(b) for b in batches], lambda: [fast.sampler_weight(b, 0.0, 0.5) for b in batches], 3)
    out["sampler_weight_us_per_batch_of_32"] = {"core": 1e6 * t_ref / len(batches), "prototype": 1e6 * t_new / len(batches),
                                               "speedup": t_ref / t_new}
    # the goal's minimization
    from fingerlift.hollow.goal import N_CONE, _work_coefficients

    psi_c, v2 = space.lift_off_line
    poly = space.constraint_polynomials(psi_c, v2)[:N_CONE]
    w = _work_coefficients(space, psi_c, v2)
    b_ref, iv_ref = goal_mod._minimize(poly, w, space.rtol)
    b_new, iv_new = minimize_vectorized(poly, w, space.rtol)
    out["minimize_same"] = bool(b_ref == b_new and len(iv_ref) == len(iv_new) and
                                all(np.allclose(x, y) for x, y in zip(iv_ref, iv_new)))
    t_ref, t_new = paired(lambda: goal_mod._minimize(poly, w, space.rtol), lambda: minimize_vectorized(poly, w, space.rtol), 51)
    out["minimize_us"] = {"core": 1e6 * t_ref, "prototype": 1e6 * t_new, "speedup": t_ref / t_new}
    # the model: one factorization instead of two, no scipy fancy indexing for K_ii
    sc = fl.load_scenario(EXAMPLES / "ellipse_hollow.toml")
    obj = sc.build_object()
    g = sc.grasp
    K, G = obj.stiffness(), obj.gravity()
    rest, C6, J, S = one_factorization_model(K, G, sc.finger_nodes, sc.support_nodes)
    scale = np.abs(space.C).max()
    out["model_max_rel_diff"] = {"rest": float(np.abs(rest - space.rest_displacement).max() / np.abs(space.rest_displacement).max()),
                                 "C": float(np.abs(C6 - space.C).max() / scale),
                                 "J": float(np.abs(J - space.J).max() / np.abs(space.J).max()),
                                 "S": float(np.abs(S - space.response).max() / np.abs(space.response).max())}

    def core_model():
        pre = PreparedRing.of(obj, sc.support_nodes)
        HollowCSpace.build(obj, sc.finger_nodes, sc.support_nodes, g.friction, prepared=pre)

    def new_model():
        one_factorization_model(obj.stiffness(), obj.gravity(), sc.finger_nodes, sc.support_nodes)

    t_ref, t_new = paired(core_model, new_model, 31)
    out["model_ms"] = {"core (PreparedRing.of + HollowCSpace.build)": 1e3 * t_ref,
                       "prototype (assembly + one LU, rest, C, J, S)": 1e3 * t_new, "speedup": t_ref / t_new}
    rest_b, C6_b, J_b, S_b = banded_model(K, G, sc.finger_nodes, sc.support_nodes)
    out["banded_max_rel_diff"] = {"rest": float(np.abs(rest_b - space.rest_displacement).max() / np.abs(space.rest_displacement).max()),
                                  "C": float(np.abs(C6_b - space.C).max() / scale),
                                  "J": float(np.abs(J_b - space.J).max() / np.abs(space.J).max()),
                                  "S": float(np.abs(S_b - space.response).max() / np.abs(space.response).max())}

    def banded():
        banded_model(obj.stiffness(), obj.gravity(), sc.finger_nodes, sc.support_nodes)

    t_ref, t_new = paired(core_model, banded, 31)
    out["model_banded_ms"] = {"core (PreparedRing.of + HollowCSpace.build)": 1e3 * t_ref,
                              "prototype (assembly + banded Cholesky, rest, C, J, S)": 1e3 * t_new, "speedup": t_ref / t_new}
    Kc = sp.csr_matrix(K)
    free = np.setdiff1d(np.arange(K.shape[0]), [2 * sc.support_nodes[0] + 1, 2 * sc.support_nodes[1] + 1, 2 * sc.support_nodes[0]])
    out["submatrix_same"] = bool(abs(Kc[free][:, free] - reduced_submatrix(Kc, free)).max() == 0)
    t_ref, t_new = paired(lambda: Kc[free][:, free].tocsc(), lambda: reduced_submatrix(Kc, free), 51)
    out["submatrix_us"] = {"core (K[free][:, free].tocsc())": 1e6 * t_ref, "prototype (renumbered COO)": 1e6 * t_new,
                           "speedup": t_ref / t_new}
    return out


def ring_band_order(n: int) -> np.ndarray:
    """Nodes of a ring in zig-zag order 0, n-1, 1, n-2, ...: neighbours along the ring stay within
    4 places, so K (which couples nodes up to 2 apart through bending) becomes a band of half-width 9 dofs."""
    order = np.empty(n, dtype=int)
    order[0::2] = np.arange((n + 1) // 2)
    order[1::2] = n - 1 - np.arange(n // 2)
    return order


def banded_model(K, G, fingers, supports):
    """Prototype: :func:`one_factorization_model` with a banded Cholesky (LAPACK pbtrf) instead of splu.

    The ring's dofs are renumbered in zig-zag order (:func:`ring_band_order`), the seven contact
    dofs dropped, and the symmetric positive definite K_ii stored as a band; everything else is as
    in :func:`one_factorization_model`. For rings only (a solid's K is not a narrow band).
    """
    import scipy.linalg as la

    f1, f2 = fingers
    s1, s2 = supports
    dofs = np.array([2 * f1, 2 * f1 + 1, 2 * f2, 2 * f2 + 1, 2 * s1 + 1, 2 * s2 + 1, 2 * s1])
    coo = sp.coo_matrix(K)
    N = K.shape[0]
    nodes = ring_band_order(N // 2)
    dof_order = np.column_stack([2 * nodes, 2 * nodes + 1]).ravel()
    is_contact = np.zeros(N, bool)
    is_contact[dofs] = True
    free = dof_order[~is_contact[dof_order]]  # free dofs in band order
    pos = np.full(N, -1)
    pos[free] = np.arange(len(free))
    cpos = np.full(N, -1)
    cpos[dofs] = np.arange(7)
    r, c, v = coo.row, coo.col, coo.data
    pr, pc = pos[r], pos[c]
    ff = (pr >= 0) & (pc >= 0) & (pc >= pr)  # upper triangle of K_ii
    u = int(np.max(pc[ff] - pr[ff]))
    ab = np.zeros((u + 1, len(free)))
    np.add.at(ab, (u + pr[ff] - pc[ff], pc[ff]), v[ff])
    fc = (pr >= 0) & (cpos[c] >= 0)
    K_ic = np.zeros((len(free), 7))
    np.add.at(K_ic, (pr[fc], cpos[c][fc]), v[fc])
    cc = (cpos[r] >= 0) & (cpos[c] >= 0)
    K_cc = np.zeros((7, 7))
    np.add.at(K_cc, (cpos[r][cc], cpos[c][cc]), v[cc])
    cho = la.cholesky_banded(ab, lower=False)
    XG = la.cho_solve_banded((cho, False), np.column_stack([K_ic, G[free]]))
    X, g = XG[:, :7], XG[:, 7]
    C7 = K_cc - K_ic.T @ X
    C7 = 0.5 * (C7 + C7.T)
    F0 = K_ic.T @ g - G[dofs]
    u_c = np.zeros(7)
    u_c[:4] = np.linalg.solve(C7[:4, :4], -F0[:4])
    disp = np.empty(N)
    disp[dofs] = u_c
    disp[free] = g - X @ u_c
    F_rest = C7 @ u_c + F0
    e = C7[:6, 6] / C7[6, 6]
    C6 = C7[:6, :6] - np.outer(e, C7[6, :6])
    S = np.zeros((N, 4))
    gauge = -C7[6, :4] / C7[6, 6]
    uc_resp = np.vstack([np.eye(4), np.zeros((2, 4)), gauge[None, :]])
    S[dofs] = uc_resp
    S[free] = -X @ uc_resp
    return disp.reshape(-1, 2), 0.5 * (C6 + C6.T), F_rest[4:6].copy(), S

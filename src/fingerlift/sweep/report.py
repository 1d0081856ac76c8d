"""Reports of a sweep store: graspable-region maps, success rates, work saved, summary, CSV.

:func:`write_report` reads a store written by :func:`fingerlift.sweep.run_sweep` and writes

* ``placements.png``: every placement as a cell of a finger x finger matrix coloured by its
  outcome (graspable by planning and by a straight squeeze, by planning only, by a straight
  squeeze only, by neither, excluded), beside the outline with each candidate node coloured
  by the share of its placements that planning can grasp;
* ``success_rate.png``: the planning success rate of every placement over its trials, and
  how many placements succeeded in 0, 1, ..., T trials (the paper's "some placements
  succeeded all 5 times while others 0");
* ``work_saved.png``: the distribution of the work saved by the planned (least-work) goal
  against the best goal a straight squeeze reaches, where both lift the object;
* ``summary.md``: the counts, the enlargement factor and the median work saved;
* ``rows.csv`` and ``excluded.csv`` (optional): every row of the store;
* ``index.html``: the viewer page (:mod:`fingerlift.viz.viewer.sweep`): the map of placements
  coloured by outcome, with hover details and, on a click, the placement's trials and verdict;
* ``compare.png`` and ``compare.md`` (optional, :func:`compare_stores`): the placements
  graspable in both of two stores of the same object and stride (e.g. swept under the linear
  and under the exact mechanics), in one only, or in neither.

Lengths are drawn in millimetres and work in millijoules; the store itself is SI. A 3-D object's
store gets its own report instead, the map drawn on the object's surface (:mod:`fingerlift.sweep.report3d`).
"""

from __future__ import annotations

from pathlib import Path

import matplotlib
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.colors import BoundaryNorm, ListedColormap, to_hex
from matplotlib.patches import Patch

from ..plan import KINDS
from ..scenario import Scenario
from ..viz.common import MM
from ..viz.viewer import write_sweep_viewer
from .placements import candidate_nodes, placements
from .reportdata import StoreData
from .store import read_meta

MJ = 1e3  # J -> mJ

#: Outcome classes of a placement: (label, colour), in the order of their codes 0, 1, ...
OUTCOMES = (
    ("not a placement (i = j)", "white"),
    ("planning and straight squeeze", "tab:green"),
    ("planning only", "tab:blue"),
    ("straight squeeze only", "tab:orange"),
    ("neither (planning failed in every trial; no verdict stored)", "tab:red"),
    ("excluded: no lift-off state", "0.85"),
    ("excluded: no motion leaves the rest state", "0.65"),
    ("excluded: finger on a support", "0.4"),
    ("excluded: fingertip cannot touch there", "0.25"),
    ("excluded: numerical error", "black"),
    ("not swept yet (the sweep did not finish)", "violet"),
    ("planned by the certifier's witness only (every RRT trial failed)", "tab:cyan"),
    ("proven unreachable (certificate)", "darkred"),
    ("unknown (RRT and certifier gave up)", "gold"),
    ("proven unreachable within a range of finger travel (bounded certificate)", "lightcoral"),
)
UNSWEPT_CODE = 10
_VERDICT_CODE = {"certificate": 11, "unreachable": 12, "unknown": 13, "unreachable_within": 14}
_EXCLUDED_CODE = {"no-lift-off": 5, "isolated-start": 6, "support": 7, "contact": 8, "error": 9}


def _outcome(stats, verdict: dict | None = None) -> int:
    """The outcome class of a swept placement; where every trial failed, its verdict decides."""
    code = {(True, True): 1, (True, False): 2, (False, True): 3, (False, False): 4}[(stats.by_planning,
                                                                                    stats.by_straight)]
    if code == 4 and verdict is not None:
        if verdict["verdict"] == "planned" and verdict["found_by"] == "certificate":
            return _VERDICT_CODE["certificate"]
        return _VERDICT_CODE.get(verdict["verdict"], code)
    return code


class SweepData(StoreData):
    """Everything a report needs from a store, read once (:class:`~fingerlift.sweep.reportdata.StoreData`
    and the candidate nodes).

    Attributes
    ----------
    scenario : Scenario
    options : SweepOptions
    meta : dict
    rows, exclusions : list of dict
    stats : list of PlacementStats
    summary : SweepSummary
    nodes : (m,) int ndarray
        Candidate finger nodes.
    """

    def __init__(self, store: str | Path):
        super().__init__(store)
        self.nodes = candidate_nodes(self.scenario, self.options.stride)
        self.mark_swept(placements(self.scenario, self.options.stride))

    def write(self, out: Path, csv: bool) -> list[Path]:
        """Write the report's files into the folder ``out`` (the module docstring's list)."""
        return _write(self, out, csv)

    def matrix(self, value_of_stats, value_of_exclusion, fill, value_of_unswept=None) -> np.ndarray:
        """A symmetric (m, m) matrix over candidate nodes, one value per placement (``fill`` on the
        diagonal, and for unswept placements unless ``value_of_unswept`` is given)."""
        index = {int(n): k for k, n in enumerate(self.nodes)}
        M = np.full((len(self.nodes), len(self.nodes)), fill, dtype=float)
        for s in self.stats:
            M[index[s.finger1], index[s.finger2]] = M[index[s.finger2], index[s.finger1]] = value_of_stats(s)
        for e in self.exclusions:
            i, j = index[e["finger1"]], index[e["finger2"]]
            M[i, j] = M[j, i] = value_of_exclusion(e)
        if value_of_unswept is not None:
            for a, b in self.unswept:
                M[index[a], index[b]] = M[index[b], index[a]] = value_of_unswept
        return M

    def node_share(self) -> np.ndarray:
        """Per candidate node: share of its placements (excluded ones included) graspable by planning."""
        index = {int(n): k for k, n in enumerate(self.nodes)}
        good = np.zeros(len(self.nodes))
        for s in self.stats:
            if s.by_planning:
                good[index[s.finger1]] += 1
                good[index[s.finger2]] += 1
        return good / max(len(self.nodes) - 1, 1)


def _node_ticks(ax, nodes: np.ndarray, count: int = 8) -> None:
    step = max(1, int(np.ceil(len(nodes) / count)))
    ticks = np.arange(0, len(nodes), step)
    for set_ticks, set_labels in ((ax.set_xticks, ax.set_xticklabels), (ax.set_yticks, ax.set_yticklabels)):
        set_ticks(ticks)
        set_labels([str(int(nodes[t])) for t in ticks])


def _draw_outline(ax, data: SweepData, values: np.ndarray, label: str):
    """The outline (mm) with candidate nodes coloured by ``values`` in [0, 1], supports and centre of mass."""
    sc = data.scenario
    pts = sc.finger_outline * MM
    closed = np.vstack([pts, pts[:1]])
    ax.plot(*closed.T, color="0.6", lw=1.0, zorder=1)
    ax.axhline(0, color="k", lw=1.0)
    sca = ax.scatter(*pts[data.nodes].T, c=values, cmap="viridis", vmin=0, vmax=1, s=36, edgecolor="k", lw=0.4,
                     zorder=3)
    plt.colorbar(sca, ax=ax, shrink=0.8, label=label)
    if sc.support_nodes is not None:
        ax.plot(*pts[list(sc.support_nodes)].T, "^", color="tab:green", ms=9, label="table supports", zorder=4)
    com = _centre_of_mass(sc)
    ax.plot(*(com * MM), "P", color="tab:red", ms=10, label="centre of mass", zorder=4)
    step = max(1, len(data.nodes) // 12)
    centre = pts.mean(axis=0)
    for n in data.nodes[::step]:
        p = pts[n]
        q = p + 0.09 * (p - centre)
        ax.annotate(str(int(n)), q, ha="center", va="center", fontsize=7)
    ax.set_aspect("equal")
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("y (mm)")
    ax.legend(loc="center", bbox_to_anchor=(0.5, 0.3), fontsize=8)  # inside the ring, below its centre


def _centre_of_mass(scenario: Scenario) -> np.ndarray:
    obj = scenario.build_object()
    w = -obj.gravity()[1::2]
    return (w[:, None] * obj.nodes[: len(w)]).sum(axis=0) / w.sum()


def _matrix_axes(ax, data: SweepData, title: str) -> None:
    _node_ticks(ax, data.nodes)
    ax.set_xlabel("finger node i")
    ax.set_ylabel("finger node j")
    ax.set_title(title, fontsize=10)


def outcome_matrix(data: SweepData) -> np.ndarray:
    """The (m, m) matrix of :data:`OUTCOMES` codes over the candidate nodes (0 on the diagonal)."""
    return data.matrix(lambda s: _outcome(s, data.verdicts.get((s.finger1, s.finger2))),
                       lambda e: _EXCLUDED_CODE[e["rule"]], 0, UNSWEPT_CODE)


def plot_placements(data: SweepData, path: Path) -> Path:
    """The map of outcomes: finger x finger matrix and the outline (see the module docstring)."""
    M = outcome_matrix(data)
    cmap = ListedColormap([c for _, c in OUTCOMES])
    norm = BoundaryNorm(np.arange(len(OUTCOMES) + 1) - 0.5, len(OUTCOMES))
    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(13, 5.6), gridspec_kw={"width_ratios": [1, 1.15]})
    ax.imshow(M, cmap=cmap, norm=norm, origin="lower", interpolation="nearest")
    _matrix_axes(ax, data, f"outcome of each placement ({data.options.trials} planning trials)")
    present = sorted(set(np.unique(M).astype(int)) - {0})
    ax.legend(handles=[Patch(facecolor=OUTCOMES[c][1], edgecolor="0.3", label=OUTCOMES[c][0]) for c in present],
              loc="upper center", bbox_to_anchor=(0.5, -0.12), ncol=2, fontsize=8)
    _draw_outline(ax2, data, data.node_share(), "share of the node's placements graspable\nby planning")
    s = data.summary
    verdicts = (f"\nverdicts: {s.verdicts.get('planned', 0)} planned, {s.verdicts.get('unreachable', 0)} proven "
                f"unreachable,\n{s.verdicts.get('unreachable_within', 0)} unreachable within a range, "
                f"{s.verdicts.get('unknown', 0)} unknown" if s.verdicts else "")
    ax2.set_title(f"{s.name}: of {s.candidates} placements, graspable\nby planning {s.by_planning}, "
                  f"by straight squeeze {s.by_straight}{verdicts}", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def plot_success_rate(data: SweepData, path: Path) -> Path:
    """Success rate per placement (matrix) and the histogram of successes per placement."""
    M = data.matrix(lambda s: s.rate, lambda e: np.nan, np.nan)
    T = data.options.trials
    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(12, 5.2))
    cmap = matplotlib.colormaps["viridis"].with_extremes(bad="0.9")
    im = ax.imshow(M, cmap=cmap, vmin=0, vmax=1, origin="lower", interpolation="nearest")
    plt.colorbar(im, ax=ax, shrink=0.85, label=f"planning success rate over {T} trials")
    _matrix_axes(ax, data, "success rate per placement (grey: excluded or not a placement)")
    counts = np.bincount([s.successes for s in data.stats], minlength=T + 1)[: T + 1]
    ax2.bar(np.arange(T + 1), counts, color="tab:blue", edgecolor="k")
    for k, c in enumerate(counts):
        ax2.annotate(str(int(c)), (k, c), ha="center", va="bottom", fontsize=8)
    ax2.set_xticks(np.arange(T + 1))
    ax2.set_xlabel(f"successful trials (of {T})")
    ax2.set_ylabel("placements")
    ax2.set_title("placements by number of successful planning trials", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def work_saved(data: SweepData) -> tuple[np.ndarray, np.ndarray]:
    """Work saved (J) and its share of the straight squeeze's work, where both lift the object."""
    both = [s for s in data.stats if s.saved is not None]
    saved = np.array([s.saved for s in both])
    return saved, np.array([s.saved / s.straight_work for s in both]) if both else np.empty(0)


def plot_work_saved(data: SweepData, path: Path) -> Path:
    """Histograms of the work saved by the planned goal against the straight-squeeze goal."""
    saved, share = work_saved(data)
    only = sum(s.by_planning and not s.by_straight for s in data.stats)
    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(12, 4.6))
    if not KINDS[data.scenario.kind].straight_goal:
        for a in (ax, ax2):
            a.annotate("not available for solids:\nno straight-squeeze goal to compare with", (0.5, 0.5),
                       xycoords="axes fraction", ha="center")
    elif len(saved):
        zero = int(np.sum(share <= 1e-9))
        ax.hist(saved * MJ, bins=30, color="tab:purple", edgecolor="k")
        ax2.hist(share * 100, bins=30, color="tab:purple", edgecolor="k")
        ax.annotate(f"{zero} of {len(saved)} placements save nothing:\nthe straight squeeze reaches the least-work "
                    "goal", (0.98, 0.95), xycoords="axes fraction", ha="right", va="top", fontsize=8)
    else:
        for a in (ax, ax2):
            a.annotate("no placement is graspable both ways", (0.5, 0.5), xycoords="axes fraction", ha="center")
    ax.set_xlabel("work saved by planning (mJ)")
    ax.set_ylabel("placements")
    ax.set_title("straight-squeeze best work minus planned goal work\n(placements graspable both ways)",
                 fontsize=10)
    ax2.set_xlabel("work saved (% of the straight squeeze's work)")
    ax2.set_ylabel("placements")
    ax2.set_title(f"relative saving; {only} more placements are graspable by planning only", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def summary_markdown(data: SweepData) -> str:
    """The Markdown summary table."""
    s, sc, T = data.summary, data.scenario, data.options.trials
    saved, share = work_saved(data)
    fmt = lambda v, unit="": "n/a" if v is None else f"{v:.4g}{unit}"  # noqa: E731
    counts = np.bincount([p.successes for p in data.stats], minlength=T + 1)
    rows = [
        ("candidate finger nodes", f"{len(data.nodes)} (every {data.options.stride}-th of {len(sc.finger_outline)} outline nodes)"),
        ("placements (unordered pairs)", s.candidates),
        *[(f"excluded: {rule}", n) for rule, n in sorted(s.excluded.items())],
        ("swept placements (complete)", f"{s.swept} ({s.complete})"),
        ("not swept yet", len(data.unswept)),
        *([("verdicts: planned / proven unreachable / unreachable within a range / unknown / excluded",
            " / ".join(str(s.verdicts.get(k, 0))
                       for k in ("planned", "unreachable", "unreachable_within", "unknown", "excluded"))),
           ("planned by the certifier's witness only", s.verdicts.get("certificate_only", 0))] if s.verdicts else []),
        (f"graspable by planning (any of {T} trials)", s.by_planning),
        ("graspable by straight squeeze (best lift-off it reaches)", s.by_straight),
        ("graspable by straight squeeze to the least-work goal", s.by_straight_to_goal),
        ("enlargement factor (planning / straight squeeze)", fmt(s.enlargement)),
        ("median work saved, placements graspable both ways", fmt(s.median_saved, " J")),
        ("median relative work saved", fmt(float(np.median(share)) * 100 if len(share) else None, " %")),
        (f"placements planned in 0 / {T} of {T} trials", f"{counts[0]} / {counts[T]}"),
    ]
    head = (f"# Sweep of `{sc.name}`\n\nseed {sc.seed}, mu {sc.grasp.mu}, kappa {sc.grasp.kappa}, "
            f"{T} trials per placement, planner budget {sc.spec.planner.max_iterations} iterations, "
            f"fingerlift {data.meta.get('fingerlift_version')}\n\n")
    table = "| quantity | value |\n|---|---|\n" + "".join(f"| {k} | {v} |\n" for k, v in rows)
    return head + table


#: Classes of a placement in a comparison of two stores: (label, colour), codes 1.. (0: i = j)
COMPARE_CLASSES = (
    ("graspable in both", "tab:green"),
    ("graspable under {a} only", "tab:blue"),
    ("graspable under {b} only", "tab:orange"),
    ("graspable in neither", "0.8"),
    ("not swept yet in one of the stores", "violet"),
)


def graspable(data: SweepData) -> dict[tuple[int, int], bool | None]:
    """Every placement of the store's object and stride -> whether it is graspable: a trial
    planned it, or its verdict is 'planned' (a certifier's witness); excluded and failed
    placements are not; None for a placement the sweep has not reached."""
    planned = {(s.finger1, s.finger2) for s in data.stats if s.by_planning}
    planned |= {p for p, v in data.verdicts.items() if v["verdict"] == "planned"}
    unswept = set(data.unswept)
    return {p: None if p in unswept else p in planned for p in placements(data.scenario, data.options.stride)}


def _class(x: bool | None, y: bool | None) -> int:
    """The COMPARE_CLASSES code (1-based) of a placement graspable (x, y) in the two stores."""
    if x is None or y is None:
        return 5
    return 1 if x and y else 2 if x else 3 if y else 4


def _model_name(data: SweepData) -> str:
    model = data.scenario.spec.mechanics.model
    return "the exact (nonlinear) model" if model == "nonlinear" else f"the {model} model"


def compare_counts(a: SweepData, b: SweepData) -> dict[str, int]:
    """The placements of two stores of the same object and stride by class: ``both``,
    ``a_only``, ``b_only``, ``neither``, ``unswept`` (not swept yet in one of them); they add
    up to the placements.

    Raises
    ------
    ScenarioError
        The stores differ in object, supports or stride.
    """
    from ..errors import ScenarioError

    if a.scenario.spec.object != b.scenario.spec.object or a.scenario.support_nodes != b.scenario.support_nodes:
        raise ScenarioError("the two stores sweep different objects or supports: nothing to compare", key="--compare")
    if a.options.stride != b.options.stride:
        raise ScenarioError(f"the two stores have different strides ({a.options.stride} and {b.options.stride})",
                            key="--compare")
    ga, gb = graspable(a), graspable(b)
    names = ("both", "a_only", "b_only", "neither", "unswept")
    counts = dict.fromkeys(names, 0)
    for p, x in ga.items():
        counts[names[_class(x, gb[p]) - 1]] += 1
    return counts


def _compare_files(a: SweepData, b: SweepData, out: Path, names: tuple[str, str]) -> list[Path]:
    counts = compare_counts(a, b)
    la, lb = _model_name(a), _model_name(b)
    if la == lb:
        la, lb = names
    labels = [label.format(a=la, b=lb) for label, _ in COMPARE_CLASSES]
    ga, gb = graspable(a), graspable(b)
    code = {p: _class(x, gb[p]) for p, x in ga.items()}
    index = {int(n): k for k, n in enumerate(a.nodes)}
    M = np.zeros((len(a.nodes), len(a.nodes)))
    for (i, j), c in code.items():
        M[index[i], index[j]] = M[index[j], index[i]] = c
    cmap = ListedColormap(["white"] + [c for _, c in COMPARE_CLASSES])
    norm = BoundaryNorm(np.arange(len(COMPARE_CLASSES) + 2) - 0.5, len(COMPARE_CLASSES) + 1)
    fig, ax = plt.subplots(figsize=(6.4, 6.6))
    ax.imshow(M, cmap=cmap, norm=norm, origin="lower", interpolation="nearest")
    _matrix_axes(ax, a, f"{a.scenario.name}: {len(code)} placements, graspable under\n{la} and under {lb}")
    present = sorted(set(code.values()))  # no legend entry for an empty class
    ax.legend(handles=[Patch(facecolor=COMPARE_CLASSES[c - 1][1], edgecolor="0.3",
                             label=f"{labels[c - 1]} ({list(counts.values())[c - 1]})") for c in present],
              loc="upper center", bbox_to_anchor=(0.5, -0.12), ncol=2, fontsize=8)
    fig.tight_layout()
    png = out / "compare.png"
    fig.savefig(png, dpi=120)
    plt.close(fig)
    md = out / "compare.md"
    lines = [f"# {a.scenario.name}: graspable placements under {la} and {lb}", "",
             (f"{len(code)} placements (stride {a.options.stride}); graspable means a trial planned it or its "
              "verdict is 'planned'; excluded placements are graspable in neither."), "", "| class | placements |", "|---|---|"]
    lines += [f"| {label} | {n} |" for label, n in zip(labels, counts.values()) if n or label != labels[-1]]
    md.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return [png, md]


def compare_stores(a: str | Path, b: str | Path, out_dir: str | Path) -> list[Path]:
    """Compare two sweep stores of the same object and stride (e.g. one swept under the linear
    model, one under the exact one): write ``compare.png`` (finger x finger matrix: graspable in
    both, in one only, in neither) and ``compare.md`` (the counts) into ``out_dir`` (created;
    other files in it are kept).

    Returns
    -------
    list of Path
        The files written.

    Raises
    ------
    ScenarioError
        A store is missing or not a sweep store, or the two differ in object or stride.
    """
    da, db = SweepData(a), SweepData(b)
    compare_counts(da, db)  # checks before anything is written
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    return _compare_files(da, db, out, (Path(a).name, Path(b).name))


def read_store(store: str | Path):
    """The report's view of a store: :class:`SweepData`, or the kind's own (``plan.KINDS``'
    ``sweep_report``: 3-D objects, :class:`fingerlift.sweep.report3d.SweepData3D`)."""
    kind = Scenario.from_dict(read_meta(store)["scenario"]).kind
    cls = KINDS[kind].sweep_report_class() if kind in KINDS else None
    return (cls or SweepData)(store)


def write_report(store: str | Path, out_dir: str | Path, csv: bool = True, warn=None,
                 compare: str | Path | None = None, force: bool = False) -> list[Path]:
    """Write the maps, statistics and summary of a sweep store into ``out_dir``.

    Parameters
    ----------
    store : path
        SQLite store written by :func:`fingerlift.sweep.run_sweep`.
    out_dir : path
        Output directory (created).
    csv : bool
        Also export ``rows.csv`` and ``excluded.csv``.
    warn : callable, optional
        Called with a one-line warning when the store is partial (unswept placements are
        counted in ``summary.md`` and drawn as their own category).
    compare : path, optional
        A second store of the same object and stride: also write ``compare.png`` and
        ``compare.md`` (:func:`compare_stores`).
    force : bool
        Write into a folder holding files no fingerlift run wrote (:class:`fingerlift.output.RunFolder`).

    Notes
    -----
    The store is read read-only; ``out_dir`` is checked before any work and receives this
    report's files only, swapped in at the end (:class:`fingerlift.output.RunFolder`).

    Returns
    -------
    list of Path
        The files written.

    Raises
    ------
    ScenarioError
        The store is missing or not a sweep store (nothing is written).
    OutputError
        ``out_dir`` cannot receive the report.
    """
    from ..output import RunFolder, check_out_dir

    inputs = [store] + ([compare] if compare is not None else [])
    check_out_dir(out_dir, force=force, inputs=inputs)
    data = read_store(store)  # reads and validates before anything is written
    other = None
    if compare is not None:
        if not isinstance(data, SweepData):
            from ..errors import ScenarioError

            raise ScenarioError("not available for this kind of object's stores yet", key="--compare")
        other = SweepData(compare)
        compare_counts(data, other)
    run = RunFolder(out_dir, "report", force=force, inputs=inputs)
    with run:
        files = data.write(run.path, csv)
        if other is not None:
            files += _compare_files(data, other, run.path, (Path(store).name, Path(compare).name))
        run.commit()
    message = data.partial()
    if message and warn is not None:
        warn(message)
    return [run.final(f) for f in files]


def _num(value, unit: str = "", factor: float = 1.0, digits: int = 4) -> str:
    return "null" if value is None else f"{value * factor:.{digits}g}{' ' + unit if unit else ''}"


def viewer_page(data: SweepData):
    """The values the sweep's viewer page draws (:class:`fingerlift.viz.viewer.sweep.SweepPage`):
    every placement's outcome, its trials (lengths in mm, work in mJ, margins in degrees) and
    its verdict or exclusion."""
    from ..viz.viewer.sweep import Placement, SweepPage

    M = outcome_matrix(data)
    index = {int(n): k for k, n in enumerate(data.nodes)}
    stats = {(s.finger1, s.finger2): s for s in data.stats}
    excluded = {(e["finger1"], e["finger2"]): e for e in data.exclusions}
    trials: dict = {}
    for r in data.rows:
        trials.setdefault((r["finger1"], r["finger2"]), []).append(r)
    out = []
    for a, b in placements(data.scenario, data.options.stride):
        label, color = OUTCOMES[int(M[index[a], index[b]])]
        v = data.verdicts.get((a, b))
        xy = np.asarray(data.scenario.finger_outline)[[a, b]]
        rows = [("fingers = (the scenario's key, m)", "[[%.6g, %.6g], [%.6g, %.6g]]" % tuple(xy.ravel()))]
        if v is not None:
            rows += [("verdict", v["verdict"]), ("found by", v["found_by"] or "null"), ("detail", v["detail"] or "")]
            if v.get("exact_ok") is not None:
                rows.append(("holds under exact mechanics", "yes" if v["exact_ok"] else "no"))
        s = stats.get((a, b))
        if s is not None:
            rows += [("planned in trials", f"{s.successes} of {s.trials}"),
                     ("work of the goal", _num(s.work, "mJ", MJ)),
                     ("least work a straight squeeze reaches", _num(s.straight_work, "mJ", MJ)),
                     ("work saved by planning", _num(s.saved, "mJ", MJ))]
        e = excluded.get((a, b))
        if e is not None:
            rows += [("excluded by rule", e["rule"]), ("why", e["reason"])]
        if (a, b) in data.unswept:
            rows.append(("state", "not swept yet"))
        tr = [{"trial": r["trial"], "planned": "yes" if r["planned"] else "no",
               "straight": "yes" if r["straight"] else "no", "work (mJ)": _num(r["work"], "", MJ),
               "goal (mm)": "null" if r["goal_1x"] is None else
               "(" + ", ".join(f"{r[k] * MM:.3g}" for k in ("goal_1x", "goal_1y", "goal_2x", "goal_2y")) + ")",
               "segments": _num(r["segments"]), "iterations": _num(r["iterations"]),
               "min margin (deg)": _num(r["min_margin"], "", float(np.degrees(1.0))),
               "seconds": _num(r["seconds"], "", 1.0, 3)} for r in sorted(trials.get((a, b), []),
                                                                         key=lambda r: r["trial"])]
        hover = label + (f"; {s.successes}/{s.trials} trials planned" if s is not None else "")
        if v is not None and v["verdict"] in ("unreachable", "unknown"):
            hover += f"; {v['verdict']}"
        out.append(Placement(a, b, label, to_hex(color), hover, rows, tr))
    sm = data.summary
    summary = [("placements", sm.candidates), ("graspable by planning", sm.by_planning),
               ("graspable by a straight squeeze", sm.by_straight),
               ("trials per placement, stride", f"{data.options.trials}, {data.options.stride}")]
    if sm.verdicts:
        summary.append(("verdicts: planned / proven unreachable / unreachable within a range / unknown / excluded",
                        " / ".join(str(sm.verdicts.get(k, 0)) for k in ("planned", "unreachable", "unreachable_within",
                                                                        "unknown", "excluded"))))
    if data.unswept:
        summary.append(("not swept yet", len(data.unswept)))
    support = data.scenario.support_nodes
    return SweepPage(data.scenario.name, [int(n) for n in data.nodes], np.asarray(data.scenario.finger_outline),
                     None if support is None else list(support), data.node_share(), out, summary)


def _write(data: SweepData, out: Path, csv: bool) -> list[Path]:
    files = [plot_placements(data, out / "placements.png"), plot_success_rate(data, out / "success_rate.png"),
             plot_work_saved(data, out / "work_saved.png")]
    (out / "summary.md").write_text(summary_markdown(data), encoding="utf-8")
    files.append(out / "summary.md")
    files.append(write_sweep_viewer(viewer_page(data), out / "index.html"))
    if csv:
        files += data.write_tables(out)
    return files

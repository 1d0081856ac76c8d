"""The trust report of a plan under geometrically exact mechanics: shared limits and the
one-line warning the command line prints when a plan does not hold (plan.json's
``nonlinear`` key, for hollow and solid objects alike, and ``fingerlift show``'s rest check).

This module knows no object kind: it reads only the report's keys

    model, lifts_at_goal, table_force_at_goal (N), extra_lift (m or None),
    min_cone_margin_deg, min_true_cone_margin_deg (deg or None), sag (m), sag_ratio,
    rest_stable, self_intersecting, ok

and, when present, ``verdict`` (:func:`trust_verdict`, appended to the line), ``mu_required``,
``max_penetration`` (m, deepest node below the table; judged against the object's size, which
:func:`trust_warning` is given) and ``table`` ("nodes" when every node is a table contact),
``rest_stability`` (the rest state's lowest constrained stiffness over the
undeformed object's), ``error`` (why the exact computation stopped), ``modes_consistent``,
``first_inconsistent_state`` and ``inconsistency`` (solids: the first state whose contact
modes fail under exact mechanics, and how).
"""

from __future__ import annotations

#: Largest rest sag, relative to the object's size, below which the linear model is trusted.
SAG_RATIO_LIMIT = 0.05
#: A cone margin above -CONE_TOL_DEG degrees counts as inside (round-off of an active cone).
CONE_TOL_DEG = 1e-6
#: A node deeper below the table than this fraction of the object's size is a penetration, not
#: round-off (the linear table model's tolerance too): the plan does not hold.
PENETRATION_RTOL = 1e-9
#: trust_verdict's "marginal": at most this much more friction than mu ...
MARGINAL_MU_RATIO = 1.05
#: ... at most this fraction of the weight left on the table at the goal ...
MARGINAL_TABLE_RATIO = 0.01
#: ... and no node deeper below the table than this fraction of the object's size.
MARGINAL_PENETRATION_RATIO = 1e-3


def trust_verdict(report: dict, mu: float, weight: float, size: float) -> str:
    """"holds", "marginal" or "fails": what a user can act on (docs/outputs.md).

    "holds" when ``report["ok"]``. "marginal" when the exact computation ran, the rest is
    stable, nothing crosses itself, and what fails is small: ``mu_required`` at most
    MARGINAL_MU_RATIO mu, at most MARGINAL_TABLE_RATIO of the weight on the table at the goal,
    ``max_penetration`` at most MARGINAL_PENETRATION_RATIO of the size. Otherwise "fails".
    """
    if report.get("ok"):
        return "holds"
    if report.get("error") or not report.get("rest_stable", True) or report.get("self_intersecting"):
        return "fails"
    need = report.get("mu_required")
    table = report.get("table_force_at_goal")
    depth = report.get("max_penetration")
    if need is None or table is None:
        return "fails"
    small = (need <= MARGINAL_MU_RATIO * mu and table <= MARGINAL_TABLE_RATIO * weight
             and (depth is None or depth <= MARGINAL_PENETRATION_RATIO * size))
    return "marginal" if small else "fails"


def trust_warning(report: dict | None, has_path: bool = True, exact_planning: bool = True,
                  size: float | None = None) -> str | None:
    """One plain-English line: what fails under exact mechanics, how badly, and what to do.

    Parameters
    ----------
    report : dict or None
        A ``nonlinear`` report (the keys of the module docstring).
    has_path : bool
        Whether the report's plan had a path to check (False: only the rest state is judged).
    exact_planning : bool
        Whether the object's kind can be planned under exact mechanics (rings; solids are planned
        linear only): only then is ``[mechanics] model = "nonlinear"`` advised.
    size : float, optional
        The object's size (m): with it, a ``max_penetration`` beyond PENETRATION_RTOL of it is
        named (and ``[mechanics] table = "nodes"`` advised where only the supports touch).

    Returns
    -------
    str or None
        ``"warning: under exact mechanics <what fails, how badly>: <what to do>."``; None when
        ``report`` is missing or ``report["ok"]`` is true.
    """
    if not report or report.get("ok", True):
        return None
    error = report.get("error")
    if error and report.get("sag") is None:
        return (f"warning: under exact mechanics no rest state was found ({error}): the plan is untested there; "
                "use a stiffer material or another outline.")
    parts, advice = [], []
    if not report.get("rest_stable", True):
        s = report.get("rest_stability")
        parts.append("the object is not stable at rest on its supports"
                     + (f" (stability {s:.2g} of the undeformed object's)" if s is not None else ""))
        advice.append("use a stiffer material or other supports")
    if report.get("self_intersecting"):
        parts.append("the deformed object crosses itself")
        advice.append("use a stiffer material")
    path_fails = False
    if error:
        parts.append(f"the exact replay stopped: {error}")
        path_fails = True
    elif has_path:
        if not report.get("lifts_at_goal", True) and report.get("table_force_at_goal") is not None:
            parts.append(f"the object does not lift at the goal (the table still carries "
                         f"{report['table_force_at_goal']:.2g} N)")
            extra = report.get("extra_lift")
            if extra is not None:
                advice.append(f"lift the fingers {1e3 * extra:.2g} mm further")
            path_fails = True
        if report.get("modes_consistent") is False:
            k = report.get("first_inconsistent_state")
            why = report.get("inconsistency")
            parts.append("the contact modes of the plan do not hold" + (f" from state {k} on" if k is not None else "")
                         + (f" ({why})" if why else ""))
            advice.append("the object leaves the table later along the path than planned" if why and "table" in why
                          else "expect the fingertips to slip or separate there")
            path_fails = True
        m, t = report.get("min_cone_margin_deg"), report.get("min_true_cone_margin_deg")
        if m is not None and m < -CONE_TOL_DEG:
            where = ("" if t is None else f" ({-t:.2g} degrees outside the true friction cone: the fingers slip)"
                     if t < 0 else f" (inside the true friction cone by only {t:.2g} degrees)")
            parts.append(f"a finger force leaves the cone narrowed by kappa by {-m:.2g} degrees{where}")
            advice.append("lower kappa or move the fingers")
            path_fails = True
    depth = report.get("max_penetration")
    if has_path and not error and depth is not None and size and depth > PENETRATION_RTOL * size:
        parts.append(f"a node goes {1e3 * depth:.2g} mm below the table"
                     + ("" if report.get("table") == "nodes" else " (only the two supports touch it in this model)"))
        if report.get("table") != "nodes":
            advice.append('plan with [mechanics] table = "nodes"')
        path_fails = True
    sag = report.get("sag_ratio")
    if sag is not None and sag > SAG_RATIO_LIMIT:
        parts.append(f"the object sags {100 * sag:.2g} % of its size at rest, beyond the linear model's range")
        path_fails = path_fails or has_path
    if path_fails:
        if not exact_planning:
            advice.append("solids are planned under linear mechanics only: a stiffer material or a smaller "
                          "squeeze keeps the plan in the linear range")
        else:
            advice.append('plan with [mechanics] model = "nonlinear"' if report.get("model", "linear") == "linear"
                          else "replan")
    if not parts:
        parts.append("the plan has no path to check" if not has_path else "the plan fails the exact-mechanics check")
    advice = list(dict.fromkeys(advice))  # once each, in order
    line = "warning: under exact mechanics " + "; ".join(parts)
    line += ": " + "; ".join(advice) + "." if advice else "."
    verdict = report.get("verdict")
    if verdict is not None:
        line += f" Verdict: {verdict}" + (f" (needs mu = {report['mu_required']:.3g})"
                                          if report.get("mu_required") is not None else "") + "."
    return line

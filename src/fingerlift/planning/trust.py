"""The trust report of a plan under geometrically exact mechanics: shared limits and the
one-line warning the command line prints when a plan does not hold (plan.json's
``nonlinear`` key, for hollow and solid objects alike).

This module knows no object kind: it reads only the report's keys

    model, lifts_at_goal, table_force_at_goal (N), extra_lift (m or None),
    min_cone_margin_deg, min_true_cone_margin_deg (deg or None), sag (m), sag_ratio,
    rest_stable, self_intersecting, ok

and, when present, ``modes_consistent``, ``first_inconsistent_state`` and ``inconsistency``
(solids: the first state whose contact modes fail under exact mechanics, and how).
"""

from __future__ import annotations

#: Largest rest sag, relative to the object's size, below which the linear model is trusted.
SAG_RATIO_LIMIT = 0.05


def trust_warning(report: dict | None) -> str | None:
    """One plain-English line saying what fails under exact mechanics, how badly, and what to do;
    None when ``report`` is missing or ``report["ok"]`` is true."""
    if not report or report.get("ok", True):
        return None
    parts, advice = [], []
    if not report.get("rest_stable", True):
        parts.append("the resting state is not stable under exact mechanics")
        advice.append("use a stiffer material or another outline")
    if report.get("self_intersecting"):
        parts.append("the deformed object crosses itself")
        advice.append("use a stiffer material")
    if not report.get("lifts_at_goal", True):
        force = report.get("table_force_at_goal")
        extra = report.get("extra_lift")
        msg = "the goal does not lift the object"
        if force is not None:
            msg += f" (the table still carries {force:.3g} N)"
        parts.append(msg)
        if extra is not None:
            advice.append(f"lift the fingers {1e3 * extra:.3g} mm further")
    if report.get("modes_consistent") is False:
        k = report.get("first_inconsistent_state")
        why = report.get("inconsistency")
        parts.append("the contact modes of the plan do not hold" + (f" from state {k} on" if k is not None else "")
                     + (f" ({why})" if why else ""))
        if why and "table" in why:
            advice.append("the object leaves the table later along the path than planned")
        else:
            advice.append("expect the fingertips to slip or separate there")
    for key, cone in (("min_true_cone_margin_deg", "the friction cone"),
                      ("min_cone_margin_deg", "the cone narrowed by kappa")):
        m = report.get(key)
        if m is not None and m < 0:
            parts.append(f"a finger force leaves {cone} by {-m:.2g} degrees")
            advice.append("lower kappa or move the fingers")
            break
    sag = report.get("sag_ratio")
    if sag is not None and sag > SAG_RATIO_LIMIT:
        parts.append(f"the object sags {100 * sag:.2g} % of its size at rest, beyond the linear model's range")
        advice.append('plan with [mechanics] model = "nonlinear"')
    if not parts:
        parts.append("the plan fails the exact-mechanics check")
    advice = list(dict.fromkeys(advice))  # once each, in order
    line = "warning: under exact mechanics " + "; ".join(parts)
    return line + (": " + "; ".join(advice) + "." if advice else ".")

"""The certifier for scenarios and sweeps: which placements it can decide, a scenario's placement
certified and bound to it, and a sweep's verdict for a placement."""

from __future__ import annotations

from ..goal import least_work_goal
from .record import REACHABLE, TABLE_MODELS, UNKNOWN, UNREACHABLE, UNREACHABLE_WITHIN, Verdict
from .search import Certifier, CertifyOptions, certify


def not_certifiable_reason(scenario, table: str = "supports") -> str | None:
    """Why a hollow scenario's placement cannot be certified, or None when it can.

    Only hollow (2-D ring) objects under the linear model have a C-space cut by quadratics (the
    factorized eqs. 17-18 and eq. 19) that cells can bound rigorously; the geometrically exact
    (nonlinear) model's forces are the solution of a nonlinear equilibrium, not polynomials of
    Psi, with no closed-form bounds on a cell. (A solid's contact set changes with the state,
    Section IV: other kinds have no certifier, :data:`fingerlift.plan.KINDS` says why.)
    ``table`` is the table model handed down (:data:`TABLE_MODELS`); any other is refused.
    """
    model = getattr(getattr(scenario.spec, "mechanics", None), "model", "linear")
    if model != "linear":
        return (f"not certifiable: under the {model} model the forces solve a nonlinear equilibrium and are not "
                f"polynomials of Psi, so no cell bound is rigorous")
    if table not in TABLE_MODELS:
        return f"not certifiable: the table model {table!r} is none of {', '.join(TABLE_MODELS)}"
    return None


def certify_scenario(scenario, options: CertifyOptions | None = None, table: str | None = None):
    """Build the scenario's placement and certify it, the certificate bound to the scenario.
    ``table`` is the table model (:data:`TABLE_MODELS`), by default the scenario's
    ``[mechanics] table``. Returns (verdict, space, goal); space and goal are None when the
    scenario is not certifiable."""
    if table is None:
        table = scenario.spec.mechanics.table
    why = not_certifiable_reason(scenario, table)
    if why is not None:
        return Verdict(UNKNOWN, why, box=(options or CertifyOptions()).box), None, None
    from ..cspace import HollowCSpace

    space = HollowCSpace.of(scenario)
    goal = least_work_goal(space)
    return certify(space, goal, options, scenario.to_dict(), table), space, goal


def placement_verdict(space, goal, planned: bool, straight: bool = False,
                      options: CertifyOptions | None = None, certifier: Certifier | None = None
                      ) -> tuple[str, str, str]:
    """One row of a sweep's ``verdicts`` table for a placement that is not excluded.

    Parameters
    ----------
    space, goal : HollowCSpace and its least-work Goal (feasible)
    planned : bool
        Some trial of the sweep planned it.
    straight : bool
        The straight squeeze from rest to the goal is valid.
    options : CertifyOptions, optional
        The certifier's options (its ``max_cells`` is the budget).
    certifier : Certifier, optional
        A :class:`Certifier` of this space and goal that already ran with a smaller budget (a
        sweep's pre-pass): it is continued up to ``options.max_cells`` rather than started afresh,
        which gives the same verdict (the search is deterministic).

    Returns
    -------
    (verdict, found_by, detail)
        ('planned', 'straight' or 'rrt', ...) when planned; else the certifier's:
        ('planned', 'certificate', ...) for a witness, ('unreachable', 'certificate', proof),
        ('unreachable_within', 'certificate', the bounded proof with its range in mm) or
        ('unknown', 'certificate', why). A planned placement is never 'unreachable' nor
        'unreachable_within'.
    """
    if planned:
        return "planned", "straight" if straight else "rrt", "planned by the sweep's trials"
    if certifier is None:
        certifier = Certifier(space, goal, options)
    v = certifier.run((options or CertifyOptions()).max_cells)
    if v.verdict == REACHABLE:
        return "planned", "certificate", f"{v.reason} ({v.cells} cells, {v.seconds:.3g} s)"
    if v.verdict in (UNREACHABLE, UNREACHABLE_WITHIN):
        return v.verdict, "certificate", f"{v.reason}; {v.cells} cells, {v.seconds:.3g} s"
    return "unknown", "certificate", v.reason


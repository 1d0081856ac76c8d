"""The viewer: one self-contained HTML page (``index.html``) of a plan or a sweep report.

:func:`write_plan_viewer` draws a plan (every replayed state behind a slider and a play button,
with the plots along the path and the trust report); :func:`write_sweep_viewer` draws a sweep
report (the map of placements, coloured by verdict, with hover details and a click that shows
the placement's summary). The pages are Bokeh documents written with Bokeh's JavaScript inlined
(:mod:`.page`): they open offline from disk, with no server and no network fetch. Nothing here
computes mechanics. Docs: docs/viewer.md.
"""

from __future__ import annotations

from pathlib import Path

from . import page

#: object kind -> module whose ``build(plan)`` returns the page's layout
_PLAN_PAGES = {"hollow": "hollow", "solid": "solid", "solid3d": "solid3d"}


def write_plan_viewer(plan, out_dir, name: str = "index.html") -> Path | None:
    """Write the viewer page of ``plan`` (a HollowPlan, a SolidPlan or a Plan3D) to ``out_dir/name``;
    None (no page) for a kind the viewer does not draw."""
    import importlib

    if plan.kind not in _PLAN_PAGES:
        return None
    module = importlib.import_module(f"{__name__}.{_PLAN_PAGES[plan.kind]}")
    return page.save_page(module.build(plan), Path(out_dir) / name, f"fingerlift: {plan.scenario.name}")


def write_sweep_viewer(report, path) -> Path:
    """Write the viewer page of a sweep report (a :class:`.sweep.SweepPage`) to ``path``."""
    from . import sweep

    return page.save_page(sweep.build(report), Path(path), f"fingerlift sweep: {report.name}")

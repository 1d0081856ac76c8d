"""Figures and animations of plans; nothing here computes mechanics.

:mod:`fingerlift.viz.common` is imported first: it selects the non-interactive Agg backend.
"""

from . import common  # noqa: F401

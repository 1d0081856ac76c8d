"""The contact modes of a solid's boundary nodes (:mod:`fingerlift.solid.contact`) and the plane's
quarter turn both contact modules use."""

from __future__ import annotations

import numpy as np

#: A boundary node's mode: no force, on the table, glued to a fingertip, slipping on it.
FREE, TABLE, STICK, SLIP = 0, 1, 2, 3


def rot90(v: np.ndarray) -> np.ndarray:
    """Rotate (..., 2) vectors by +90 degrees."""
    return np.stack([-v[..., 1], v[..., 0]], axis=-1)

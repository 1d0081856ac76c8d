"""A stiff box squeezed and lifted by two fingertips: the engines' rigid-body sanity case.

The box (side a, depth w, density rho, Young's modulus E stiff enough that it barely deforms)
rests on the frictionless table; the fingertips touch its two vertical sides at mid-height,
squeeze by ``squeeze`` each and then lift by ``lift``. Coulomb: the box hangs when each side's
friction can carry half the weight, mu N >= W / 2 for the normal force N each fingertip
presses with, and slides down through the fingertips otherwise.
"""

from __future__ import annotations

import numpy as np

from fingerlift.engines.mesh import extrude
from fingerlift.engines.scene import Scene


def box_scene(mu: float, side: float = 0.04, depth: float = 0.02, density: float = 500.0, young: float = 2e6,
              radius: float = 0.008, squeeze: float = 4e-4, lift: float = 0.004, cells: int = 4) -> Scene:
    """The sanity case as a :class:`~fingerlift.engines.scene.Scene` (Phi = (s, l) as for solids)."""
    xs = np.linspace(-side / 2, side / 2, cells + 1)
    ys = np.linspace(0.0, side, cells + 1)
    X, Y = np.meshgrid(xs, ys, indexing="ij")
    nodes = np.column_stack([X.ravel(), Y.ravel()])
    idx = np.arange(len(nodes)).reshape(cells + 1, cells + 1)
    tris = []
    for i in range(cells):
        for j in range(cells):
            a, b, c, d = idx[i, j], idx[i + 1, j], idx[i + 1, j + 1], idx[i, j + 1]
            tris += [[a, b, c], [a, c, d]]
    mesh = extrude(nodes, np.array(tris), depth)
    start = np.array([[-side / 2 - radius, side / 2, 0.0], [side / 2 + radius, side / 2, 0.0]])
    basis_s = np.array([[1.0, 0.0, 0.0], [-1.0, 0.0, 0.0]])
    up = np.array([[0.0, 1.0, 0.0], [0.0, 1.0, 0.0]])
    states = np.array([[0.0, 0.0], [squeeze, 0.0], [squeeze, lift]])
    way = np.array([start + s * basis_s + l * up for s, l in states])
    return Scene(kind="solid", name="box", motion="path", mu=mu, kappa=1.0, young=young, poisson=0.3,
                 density=density, depth=depth, mass=density * side * side * depth, size=side,
                 finger_radius=radius, finger_start=start, waypoints=way, states=states, mesh=mesh)

"""Independent re-verification of hollow-object states and paths by direct FEM solves.

Nothing here uses the reduced matrices or the constraint polynomials: each state is a
saddle-point solve of the full K with the fingers (and, before lift-off, the supports)
prescribed; forces are the reactions, normals come from the solved shape, and the cone
test is the angle itself.
"""

from __future__ import annotations

import numpy as np

from fingerlift.fem.mechanics import solve_constrained
from fingerlift.geometry import ROT90


class DirectModel:
    def __init__(self, obj, space):
        self.obj, self.space = obj, space
        self.K, self.G = obj.stiffness(), obj.gravity()
        f1, f2 = space.fingers
        s1, s2 = space.supports
        self.dofs = [2 * f1, 2 * f1 + 1, 2 * f2, 2 * f2 + 1, 2 * s1 + 1, 2 * s2 + 1]
        self.u_rest = space.rest_displacement.ravel()

    def state(self, psi):
        """(finger forces (2, 2), support forces (2,), unit normals (2, 2)) at state psi."""
        vals = np.concatenate([self.u_rest[self.dofs[:4]] + psi, [0.0, 0.0]])
        u, F = solve_constrained(self.K, self.G, self.dofs, vals)
        shape = self.obj.nodes + u.reshape(-1, 2)
        n = len(shape)
        N = np.array([ROT90 @ (shape[(i + 1) % n] - shape[(i - 1) % n]) for i in self.space.fingers])
        return F[:4].reshape(2, 2), F[4:], N / np.linalg.norm(N, axis=1, keepdims=True)

    def violation(self, psi, angle_tol=1e-6, force_floor=1e-6):
        """A description of what is violated at psi, or None when the state is valid."""
        sp_ = self.space
        f, s, N = self.state(psi)
        W = sp_.weight
        if np.any(s < -1e-8 * W):
            return f"support force {s.min():.3g} N < 0"
        for k in range(2):
            nf = np.linalg.norm(f[k])
            if nf < force_floor * W:
                continue
            theta = np.arctan2(f[k, 0] * N[k, 1] - f[k, 1] * N[k, 0], f[k] @ N[k])
            if abs(theta) > np.arctan(sp_.k) + angle_tol:
                return f"finger {k + 1} at {np.degrees(theta):.4f} deg, cone {np.degrees(np.arctan(sp_.k)):.4f}"
        return None

    def first_violation(self, a, b, samples=200):
        """Smallest sampled t in [0, 1] where the segment a -> b is invalid (None if none)."""
        for t in np.linspace(0, 1, samples):
            if self.violation((1 - t) * a + t * b) is not None:
                return t
        return None

    def check_path(self, path, samples=100):
        """Every sampled state of every segment is valid; returns the list of failures."""
        bad = []
        for i in range(len(path) - 1):
            t = self.first_violation(path[i], path[i + 1], samples)
            if t is not None:
                bad.append((i, t, self.violation((1 - t) * path[i] + t * path[i + 1])))
        return bad

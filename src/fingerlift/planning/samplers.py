"""Samplers for planners whose forces are known only at simulated tree states (solids, 2-D and 3-D).

A solid's contact forces depend on the path to a state, so the paper's vulnerability sampling
(eq. 24) cannot evaluate a sampled state; :class:`TreeVulnerabilitySampler` uses the
vulnerability of the tree state nearest the sample instead. Each kind gives its own
vulnerability of a contact state (:meth:`TreeVulnerabilitySampler.state_vulnerability`): the
samplers know no object kind.
"""

from __future__ import annotations

import numpy as np

from .protocols import sampling_box


class BoxSampler:
    """Uniform samples in the box of half-width ``scale`` |Phi*| around Phi*/2
    (:func:`~fingerlift.planning.protocols.sampling_box`)."""

    def __init__(self, goal: np.ndarray, scale: float):
        self.lo, self.hi = sampling_box(goal, scale)

    def __call__(self, rng: np.random.Generator) -> np.ndarray:
        return rng.uniform(self.lo, self.hi)


class TreeVulnerabilitySampler(BoxSampler):
    """Eq. (24) at the nearest tree state: samples in the box of :class:`BoxSampler`,
    rejection-sampled so that the vulnerability D of the tree state nearest each sample follows
    the truncated 2-variate normal g(D) of eq. (24) (mean ``mean``, std ``sigma``, on [0, 1]^2).

    The sampler is told of each new tree state (:meth:`add`, the extender's observer) with its
    simulated contact state, and accepts a uniform draw with probability
    g(D_nearest) / max g = exp(-|D - mean|^2 / (2 sigma^2)) (0 outside [0, 1]^2); after
    ``max_rejections`` refusals the last draw is taken. The tree starts at Phi = 0, the space's
    ``start`` state.

    Parameters
    ----------
    space : object
        The kind's space, with its ``start`` contact state; handed to
        :meth:`state_vulnerability`.
    goal : (d,) ndarray
        The goal Phi* (m).
    scale : float
        Half-width of the sampling box, in |Phi*|.
    mean, sigma : float
        Mean and standard deviation of g(D), eq. (24).
    max_rejections : int
        Refusals before the last draw is taken.
    """

    def __init__(self, space, goal: np.ndarray, scale: float, mean: float = 0.0, sigma: float = 0.5,
                 max_rejections: int = 200):
        super().__init__(goal, scale)
        self.space = space
        self.mean, self.sigma, self.max_rejections = float(mean), float(sigma), int(max_rejections)
        self.phis = [np.zeros(np.shape(self.lo))]
        self.D = [self.state_vulnerability(space.start)]
        self.rejections = 0

    def state_vulnerability(self, state) -> np.ndarray:
        """D = (theta_1, theta_2) / theta_mu of a contact state of :attr:`space` (the kind's)."""
        raise NotImplementedError

    def add(self, phi: np.ndarray, state) -> None:
        self.phis.append(np.asarray(phi, float))
        self.D.append(self.state_vulnerability(state))

    def acceptance(self, D: np.ndarray) -> float:
        """g(D) / max g of eq. (24)."""
        if np.any(D < 0) or np.any(D > 1):
            return 0.0
        return float(np.exp(-np.sum((D - self.mean) ** 2) / (2 * self.sigma**2)))

    def __call__(self, rng: np.random.Generator) -> np.ndarray:
        phis = np.asarray(self.phis)
        for _ in range(self.max_rejections):
            x = rng.uniform(self.lo, self.hi)
            near = int(np.argmin(np.sum((phis - x) ** 2, axis=1)))
            if rng.uniform() < self.acceptance(self.D[near]):
                return x
            self.rejections += 1
        return x

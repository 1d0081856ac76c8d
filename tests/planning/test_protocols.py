"""The planner's seams (fingerlift.planning.protocols): the one sampling box every backend
samples (centred on the midpoint of rest and goal, half-width scale |goal|), and the kinds'
plug-ins satisfying the runtime-checkable protocols the RRT calls."""

from __future__ import annotations

import numpy as np
import pytest

from fingerlift.planning.protocols import (BatchExtender, BatchSampler, Extender, MotionValidator, Sampler,
                                          sampling_box)
from fingerlift.planning.samplers import BoxSampler


@pytest.mark.parametrize("goal, scale", [([3.0, 4.0], 1.5), ([1e-3, -2e-3, 5e-4], 0.25), ([0.0, 2.0], 0.0)])
def test_the_sampling_box_is_centred_on_the_midpoint_with_half_width_scale_times_the_goal(goal, scale):
    g = np.asarray(goal)
    lo, hi = sampling_box(goal, scale)
    np.testing.assert_allclose((lo + hi) / 2, g / 2, rtol=1e-15, atol=1e-18)
    np.testing.assert_allclose((hi - lo) / 2, scale * np.linalg.norm(g), rtol=1e-15)
    assert lo.shape == hi.shape == g.shape
    if scale >= 0.5:  # the box then holds rest (0) and the goal
        assert np.all(lo <= 0) and np.all(hi >= 0) and np.all(lo <= g) and np.all(g <= hi)


def test_the_box_sampler_draws_uniformly_in_the_box_from_the_given_stream():
    s = BoxSampler(np.array([3.0, 4.0]), 1.5)  # box [-6, 9] x [-5.5, 9.5]
    x = np.array([s(np.random.default_rng(7)) for _ in range(3)])
    assert (x == x[0]).all()  # the same stream, the same draw: no hidden state
    rng = np.random.default_rng(1)
    draws = np.array([s(rng) for _ in range(4000)])
    assert np.all(draws >= s.lo) and np.all(draws <= s.hi)
    # uniform: mean at the box centre and variance (width^2 / 12), within 5 standard errors
    width = s.hi - s.lo
    assert np.all(np.abs(draws.mean(axis=0) - (s.lo + s.hi) / 2) <= 5 * width / np.sqrt(12 * 4000))
    np.testing.assert_allclose(draws.var(axis=0), width ** 2 / 12, rtol=0.1)
    assert isinstance(s, Sampler) and not isinstance(s, BatchSampler)


def test_the_kinds_plug_ins_satisfy_the_protocols():
    """What the RRT and the backends call on each kind's plug-ins (the protocols are runtime
    checkable: a class lacking a method is not a subclass)."""
    from fingerlift.hollow.planner import HollowMotionValidator, VulnerabilitySampler
    from fingerlift.solid.space import SolidExtender
    from fingerlift.solid.space import VulnerabilitySampler as SolidVulnerability
    from fingerlift.solid3d.space import BoxSampler3D, Extender3D, VulnerabilitySampler3D

    assert issubclass(HollowMotionValidator, MotionValidator) and issubclass(HollowMotionValidator, BatchExtender)
    assert issubclass(VulnerabilitySampler, BatchSampler)
    for ext in (SolidExtender, Extender3D):
        assert issubclass(ext, Extender) and not issubclass(ext, BatchExtender)  # edges from their parent's state
    for sampler in (BoxSampler, SolidVulnerability, BoxSampler3D, VulnerabilitySampler3D):
        assert issubclass(sampler, Sampler)

    class NoExtend:
        def check_motion(self, a, b):
            return True, 1.0

    assert issubclass(NoExtend, MotionValidator) and not issubclass(NoExtend, Extender)  # the check can fail

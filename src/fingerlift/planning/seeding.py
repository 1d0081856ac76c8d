"""Seeds: one source of randomness per run, passed down explicitly (never global state)."""

from __future__ import annotations

import numpy as np


def make_rng(seed) -> np.random.Generator:
    """A Generator from an int, a SeedSequence or a Generator (returned as is)."""
    if isinstance(seed, np.random.Generator):
        return seed
    return np.random.default_rng(seed)


def seed_json(seed):
    """A seed as JSON: an int as is, a SeedSequence as its entropy and spawn key, else None."""
    if isinstance(seed, np.random.SeedSequence):
        entropy = seed.entropy
        entropy = [int(e) for e in entropy] if isinstance(entropy, (list, tuple, np.ndarray)) else int(entropy)
        return {"entropy": entropy, "spawn_key": [int(k) for k in seed.spawn_key]}
    if isinstance(seed, (int, np.integer)):
        return int(seed)
    return None

"""Seeds (fingerlift.planning.seeding): one Generator per run from an int, a SeedSequence or a
Generator, and a seed written as JSON that regenerates the same stream."""

from __future__ import annotations

import json

import numpy as np

from fingerlift.planning.seeding import make_rng, seed_json


def test_a_generator_is_passed_through_and_seeds_make_numpys_streams():
    rng = np.random.default_rng(5)
    assert make_rng(rng) is rng  # the same stream continues: never re-seeded
    assert make_rng(7).random(4).tolist() == np.random.default_rng(7).random(4).tolist()
    seq = np.random.SeedSequence([3, 1, 4, 1])
    assert make_rng(seq).random(4).tolist() == np.random.default_rng(np.random.SeedSequence([3, 1, 4, 1])).random(4).tolist()
    assert make_rng(7).random() != make_rng(8).random()


def test_a_seed_as_json_regenerates_the_same_stream():
    assert seed_json(12) == 12 and seed_json(np.int64(12)) == 12 and type(seed_json(np.int64(12))) is int
    assert seed_json(None) is None and seed_json(np.random.default_rng(1)) is None  # a Generator has no seed to write
    parent = np.random.SeedSequence([2026, 3, 15, 1])  # a sweep trial's seed (planning.trials.trial_seed)
    child = parent.spawn(3)[2]
    for seq in (parent, child, np.random.SeedSequence()):  # the last: 128 bits of OS entropy
        data = json.loads(json.dumps(seed_json(seq)))
        back = np.random.SeedSequence(data["entropy"], spawn_key=data["spawn_key"])
        assert back.generate_state(8).tolist() == seq.generate_state(8).tolist()
    assert seed_json(child)["spawn_key"] == [2] and seed_json(parent) == {"entropy": [2026, 3, 15, 1], "spawn_key": []}

"""The sweep's records (fingerlift.sweep.rows): options refused value by value with the key named,
their dictionary (the store's identity) without the unset 3-D keys, canonical JSON, and the
reproducible columns."""

from __future__ import annotations

import json

import pytest

from fingerlift.errors import ScenarioError
from fingerlift.sweep.rows import OUTCOME_COLUMNS, SweepOptions, TrialRow, canonical_json


@pytest.mark.parametrize("over, key", [
    ({"stride": 0}, "stride"), ({"stride": 1.5}, "stride"), ({"trials": 0}, "trials"), ({"trials": "5"}, "trials"),
    ({"points": 1}, "points"), ({"points": 2.0}, "points"), ({"angle": 0}, "angle"), ({"angle": 90.5}, "angle"),
    ({"angle": "45"}, "angle"),
])
def test_each_bad_option_is_refused_naming_its_key(over, key):
    with pytest.raises(ScenarioError) as err:
        SweepOptions(**over)
    assert err.value.key == key


def test_the_limits_of_each_option_are_admitted():
    SweepOptions(stride=1, trials=1, points=2, angle=90)
    SweepOptions(angle=1e-9)


def test_the_options_dictionary_keeps_a_2d_stores_identity():
    assert SweepOptions(stride=3, trials=2).to_dict() == {"stride": 3, "trials": 2}  # no 3-D keys: as before them
    assert SweepOptions(stride=1, trials=2, points=40, angle=30.0).to_dict() == {"stride": 1, "trials": 2,
                                                                                "points": 40, "angle": 30.0}
    assert SweepOptions(**SweepOptions(points=8).to_dict()) == SweepOptions(points=8)


def test_canonical_json_is_the_same_text_for_equal_data_and_refuses_nan():
    a = {"b": [1, 2.5], "a": {"y": None, "x": "s"}}
    b = {"a": {"x": "s", "y": None}, "b": [1, 2.5]}
    assert canonical_json(a) == canonical_json(b) == '{"a":{"x":"s","y":null},"b":[1,2.5]}'
    assert json.loads(canonical_json(a)) == a
    with pytest.raises(ValueError):
        canonical_json({"x": float("nan")})


def test_every_column_but_the_wall_time_is_reproducible():
    assert OUTCOME_COLUMNS == tuple(c for c in TrialRow._fields if c != "seconds")
    assert TrialRow._fields[-1] == "seconds"

"""The errors (fingerlift.errors): one line naming the file and the key before what is wrong, and
the classes that decide the exit status (input errors 2; anything else is a bug)."""

from __future__ import annotations

import pytest

from fingerlift import errors


@pytest.mark.parametrize("source, key, text", [
    ("run/a.toml", "object.wall", "run/a.toml: object.wall: must be > 0"),
    (None, "--out", "--out: must be > 0"),
    ("run/a.toml", None, "run/a.toml: must be > 0"),
    (None, None, "must be > 0"),
])
def test_an_input_error_names_its_file_and_key_first(source, key, text):
    err = errors.ScenarioError("must be > 0", key=key, source=source)
    assert str(err) == text and "\n" not in str(err)
    assert (err.key, err.source, err.detail) == (key, source, "must be > 0")


def test_the_classes_that_decide_the_exit_status():
    for cls in (errors.ScenarioError, errors.OutputError, errors.LimitError):
        assert issubclass(cls, errors.InputError) and issubclass(cls, ValueError)  # exit 2
    assert issubclass(errors.LimitError, errors.ScenarioError)
    assert issubclass(errors.ExactSolveError, errors.FingerliftError)
    assert not issubclass(errors.ExactSolveError, errors.InputError)  # not the user's input

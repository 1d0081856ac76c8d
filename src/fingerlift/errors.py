"""Exception types.

Every error caused by the user's input is an :class:`InputError`: a :class:`ScenarioError`
for the scenario (an unreadable file, bad TOML, an invalid or unknown value) or an
:class:`OutputError` for an unusable output location. The CLI prints its message (one line
naming the file, key or option) and exits with status 2; anything else is a bug.
"""

from __future__ import annotations


class FingerliftError(Exception):
    """Base class of all fingerlift errors."""


class InputError(FingerliftError, ValueError):
    """Bad user input (exit status 2 on the command line).

    Parameters
    ----------
    message
        What is wrong, in one short sentence.
    key
        Dotted name of the offending key (``"object.wall"``) or option (``"--out"``), if any.
    source
        File or folder the value came from or names, if any.
    """

    def __init__(self, message: str, key: str | None = None, source: str | None = None):
        self.key = key
        self.source = source
        self.detail = message
        parts = [p for p in (source, key) if p]
        super().__init__(": ".join(parts + [message]))


class ScenarioError(InputError):
    """Invalid scenario: an unreadable file, bad TOML, or an invalid or unknown value."""


class OutputError(InputError):
    """An output location that cannot be used (a file where a folder is wanted, no write
    permission, a folder that holds something other than fingerlift results)."""


class LimitError(ScenarioError):
    """The scenario asks for more work than a stated limit (``[limits]``) allows."""


class ExactSolveError(FingerliftError, RuntimeError):
    """Newton's method (with line search and load stepping) found no equilibrium of an exact
    model: the exact ring (:mod:`fingerlift.fem.exact_ring`) or the exact solid
    (:mod:`fingerlift.fem.solid_exact`)."""

"""Exception types.

Every error caused by the user's input is a :class:`ScenarioError`; the CLI prints its
message (one or a few lines naming the file and key) and exits with status 2.
"""

from __future__ import annotations


class FingerliftError(Exception):
    """Base class of all fingerlift errors."""


class ScenarioError(FingerliftError, ValueError):
    """Invalid user input: an unreadable file, bad TOML, or an invalid or unknown value.

    Parameters
    ----------
    message
        What is wrong, in one short sentence.
    key
        Dotted name of the offending key (``"object.wall"``), if any.
    source
        File the value came from, if any.
    """

    def __init__(self, message: str, key: str | None = None, source: str | None = None):
        self.key = key
        self.source = source
        self.detail = message
        parts = [p for p in (source, key) if p]
        super().__init__(": ".join(parts + [message]))

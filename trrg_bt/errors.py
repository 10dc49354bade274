"""Errors a user can act on: where (file:line:col, node path), what, and a did-you-mean."""

from __future__ import annotations

import difflib
import reprlib
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any, NamedTuple


class Location(NamedTuple):
    """A place in a tree file; line and column are 1-based.

    A named tuple: every value of a tree has one, and a tuple is made 2-6x faster than a
    frozen dataclass and takes less than half its memory.
    """

    file: str
    line: int
    col: int

    def __str__(self) -> str:
        return f"{self.file}:{self.line}:{self.col}"


@dataclass(frozen=True)
class TreeError:
    """One problem found in a tree file."""

    location: Location | None
    message: str
    node_path: str | None = None

    def __str__(self) -> str:
        where = f"{self.location}: " if self.location else ""
        at = f"[{self.node_path}] " if self.node_path else ""
        return f"{where}{at}{self.message}"


class TreeErrors(Exception):
    """Every problem found while loading trees, reported together."""

    def __init__(self, errors: Iterable[TreeError]):
        self.errors = list(errors)
        super().__init__("\n".join(str(e) for e in self.errors))


class UsageError(Exception):
    """Bad command-line input: the CLI prints it and exits 2."""


class DriverFault(Exception):
    """A hardware or simulator fault: the runner safe-stops and exits 3."""


class StartupError(Exception):
    """A device failed its start-up check; the message says what is wrong and how to fix it.

    Raised by a backend's `start()` before the tree's first tick, so nothing has moved:
    the run ends at once with exit 3 and no safe stop.
    """


# Past these a suggestion costs more than it helps: no name is that long, no file has that
# many names, and a message stays quick to make whatever the input.
_HINT_WORD_CHARS = 100
_HINT_CANDIDATES = 5_000


def did_you_mean(word: str, candidates: Iterable[str]) -> str:
    """A ' (did you mean ...?)' suffix for the closest candidates, or ''."""
    if len(word) > _HINT_WORD_CHARS:
        return ""
    names = [c for c in candidates if len(c) <= _HINT_WORD_CHARS]
    if len(names) > _HINT_CANDIDATES:
        return ""
    matches = difflib.get_close_matches(word, names, n=3, cutoff=0.6)
    if not matches:
        return ""
    return " (did you mean " + " or ".join(f"'{m}'" for m in matches) + "?)"


_BRIEF = reprlib.Repr()
_BRIEF.maxstring = _BRIEF.maxother = 60
_BRIEF.maxlist = _BRIEF.maxtuple = 8
_BRIEF.maxdict = 4
_BRIEF.maxlevel = 3


def brief(value: Any) -> str:
    """`repr(value)`, shortened where long: messages quote what was written, whatever its size."""
    return _BRIEF.repr(value)

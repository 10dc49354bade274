"""YAML read with positions: every value remembers its file, line and column.

Errors in trees must point at `file:line:col`, so the loader works on `Located` values
instead of plain dicts. The values are composed here from the parser's events, without
recursion and within `trrg_bt.tree.limits.Limits`: any input, however malformed, comes back
as values or as errors with positions, never as an exception, a deep recursion or a
runaway alias expansion.
"""

from __future__ import annotations

import contextlib
import gc
import os
import re
import stat
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any

import yaml
from yaml.constructor import ConstructorError, SafeConstructor

from trrg_bt.errors import Location, TreeError, brief
from trrg_bt.tree.limits import LIMITS, Limits

# libyaml's parser when PyYAML has it (its events come 30x faster than the pure-Python one's).
_YamlLoader = yaml.CSafeLoader if getattr(yaml, "__with_libyaml__", False) else yaml.SafeLoader

# What YAML (and so PyYAML's reader) accepts: tab, line breaks and printable characters.
_NOT_PRINTABLE = re.compile(
    "[^\x09\x0a\x0d\x20-\x7e\x85\xa0-\ud7ff\ue000-\ufffd\U00010000-\U0010ffff]"
)

_CORE = "tag:yaml.org,2002:"
_STR, _SEQ, _MAP = _CORE + "str", _CORE + "seq", _CORE + "map"
# The tags a value may carry: YAML's plain scalars; the rest (python/*, set, binary...) build
# objects a tree has no use for.
_SCALAR_TAGS = {_CORE + name for name in ("str", "int", "float", "bool", "null", "timestamp")}


@dataclass(slots=True)
class Located:
    """A YAML value with its location; mappings also keep each key's location.

    A value that could not be read (an unknown tag, a number too long) is None with
    `readable` False: its error is reported once, where it was read.
    """

    value: Any  # dict[str, Located] | list[Located] | scalar
    loc: Location
    key_locs: Mapping[str, Location] = field(default_factory=lambda: _NO_KEYS)
    readable: bool = True

    @property
    def is_map(self) -> bool:
        return isinstance(self.value, dict)

    @property
    def is_list(self) -> bool:
        return isinstance(self.value, list)

    def plain(self) -> Any:
        """The value as ordinary Python data."""
        if isinstance(self.value, dict):
            return {k: v.plain() for k, v in self.value.items()}
        if isinstance(self.value, list):
            return [v.plain() for v in self.value]
        return self.value


_NO_KEYS: Mapping[str, Location] = MappingProxyType({})  # of scalars and lists: saves a dict each


class ValueBudget:
    """How many more YAML values a load may read: one budget for a file and its imports."""

    def __init__(self, values: int):
        self.left = values


@contextlib.contextmanager
def collector_paused() -> Iterator[None]:
    """Python's cyclic garbage collector paused (if it ran) for the duration.

    Reading and building a tree make many small objects and no garbage cycles: the
    collector would only rescan them, ever longer as they accumulate, which makes the cost
    per node grow with the tree (bench/loader_scaling.py).
    """
    collecting = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if collecting:
            gc.enable()


# --- reading the text ---------------------------------------------------------------------
def read_file(path: Path, what: str, limits: Limits = LIMITS) -> tuple[str | None, list[TreeError]]:
    """The text of the file at `path`, or why it cannot be the `what` (e.g. 'tree file').

    Only a regular file is read (a directory, a FIFO or a device is refused without
    waiting on it), at most `limits.file_bytes` of it, as UTF-8.
    """
    try:
        descriptor = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
    except OSError as error:
        return None, [TreeError(None, f"{path}: cannot read {what}: {_reason(error)}")]
    try:
        mode = os.fstat(descriptor).st_mode
        if stat.S_ISDIR(mode):
            return None, [TreeError(None, f"{path}: cannot read {what}: it is a directory")]
        if not stat.S_ISREG(mode):
            return None, [TreeError(None, f"{path}: cannot read {what}: not a regular file")]
        with os.fdopen(descriptor, "rb", closefd=False) as stream:
            data = stream.read(limits.file_bytes + 1)
    except OSError as error:
        return None, [TreeError(None, f"{path}: cannot read {what}: {_reason(error)}")]
    finally:
        os.close(descriptor)
    if len(data) > limits.file_bytes:
        message = f"the file is larger than the limit of {limits.file_bytes:,} bytes"
        return None, [TreeError(Location(str(path), 1, 1), message)]
    return decode(data, str(path))


def _reason(error: OSError) -> str:
    if isinstance(error, FileNotFoundError):
        return "no such file"
    return (error.strerror or str(error)).lower()


def decode(data: bytes, file: str) -> tuple[str | None, list[TreeError]]:
    """UTF-8 bytes as text (a leading byte-order mark dropped), or where they are not."""
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as error:
        before = data[: error.start]
        line_start = before.rfind(b"\n") + 1
        column = len(before[line_start:].decode("utf-8", "replace")) + 1
        loc = Location(file, before.count(b"\n") + 1, column)
        byte = data[error.start]
        return None, [TreeError(loc, f"not UTF-8 text: byte 0x{byte:02x} (save the file as UTF-8)")]
    return text.removeprefix("\ufeff"), []


def _check_text(text: str, file: str, limits: Limits) -> list[TreeError]:
    """Size and characters, checked before the parser sees the text."""
    too_big = len(text) > limits.file_bytes  # each character is a byte or more
    if too_big or len(text.encode("utf-8", "surrogatepass")) > limits.file_bytes:
        message = f"the file is larger than the limit of {limits.file_bytes:,} bytes"
        return [TreeError(Location(file, 1, 1), message)]
    bad = _NOT_PRINTABLE.search(text)
    if bad is None:
        return []
    char = bad.group()
    name = "a control character" if ord(char) < 0xA0 else "a character YAML does not allow"
    return [
        TreeError(
            _position(text, bad.start(), file),
            f"{name} (U+{ord(char):04X}) is not allowed: only tabs, line breaks and printable"
            " characters",
        )
    ]


def _position(text: str, index: int, file: str) -> Location:
    line_start = text.rfind("\n", 0, index) + 1
    return Location(file, text.count("\n", 0, index) + 1, index - line_start + 1)


# --- parsing ------------------------------------------------------------------------------
def parse(
    text: str, file: str, limits: Limits = LIMITS, budget: ValueBudget | None = None
) -> tuple[Located | None, list[TreeError]]:
    """Parse one YAML document; problems come back as TreeErrors, not exceptions.

    Args:
        budget: the values the load may still read (shared with the files it imports);
            a new one of `limits.values` when None. Spent by what this file holds.
    """
    budget = budget if budget is not None else ValueBudget(limits.values)
    errors = _check_text(text, file, limits)
    if errors:
        return None, errors
    loader = _YamlLoader(text)
    composer = _Composer(loader, file, limits, budget)
    try:
        with collector_paused():
            root = composer.compose()
    except yaml.MarkedYAMLError as error:
        mark = error.problem_mark or error.context_mark
        loc = _loc(file, mark) if mark else Location(file, 1, 1)
        return None, [*composer.errors, TreeError(loc, _syntax_message(error, text, mark, limits))]
    except yaml.YAMLError as error:  # a reader error: the checks above should catch them
        position = getattr(error, "position", None)
        loc = _position(text, position, file) if position is not None else Location(file, 1, 1)
        return None, [*composer.errors, TreeError(loc, f"YAML error: {error}")]
    finally:
        loader.dispose()
    if root is None and not composer.errors:
        return None, [TreeError(Location(file, 1, 1), "the file is empty")]
    return root, composer.errors


def parse_value(text: str, where: str, limits: Limits = LIMITS) -> tuple[Any, list[TreeError]]:
    """One YAML value written outside a file (a `--set` value), as plain data."""
    root, errors = parse(text, where, limits)
    if errors:
        return None, errors
    return (root.plain() if root is not None else None), []


def _loc(file: str, mark: yaml.Mark) -> Location:
    return Location(file, mark.line + 1, mark.column + 1)


def _syntax_message(
    error: yaml.MarkedYAMLError, text: str, mark: yaml.Mark | None, limits: Limits
) -> str:
    if error.problem == "exceeded maximum nesting depth":  # libyaml's own limit, past ours
        return f"nested too deep: the limit is {limits.depth} levels"
    message = f"YAML syntax error: {error.problem or error}"
    if mark is None or "cannot start any token" not in message:
        return message
    lines = text.split("\n", mark.line + 1)
    line = lines[mark.line] if mark.line < len(lines) else ""
    char = line[mark.column] if mark.column < len(line) else ""
    if char == "\t":
        return message + ": a tab (indent with spaces)"
    return message + (f": {char!r}" if char else "")


class _Stop(Exception):
    """A limit was passed: composing ends with the error already recorded."""


_UNREADABLE = object()  # a scalar that could not be read (the error is reported)
_NO_KEY = object()  # a mapping waits for its next key
_BAD_KEY = object()  # the key just read is unusable: its value is read and dropped


@dataclass(slots=True)
class _Open:
    """A mapping or list being composed."""

    located: Located
    is_map: bool
    anchor: str | None
    values_before: int  # the load's value count when it opened, to size it for aliases
    height: int = 1  # levels of nesting, itself included
    key: Any = _NO_KEY
    key_loc: Location | None = None


@dataclass(frozen=True, slots=True)
class _Anchored:
    located: Located
    values: int  # what an alias to it copies
    height: int


class _Composer:
    """Located values from parser events, on an explicit stack, every limit checked as it
    is reached: nesting at each opening, the value budget at each value and each alias
    (which counts all it copies), string length at each scalar."""

    def __init__(self, loader: Any, file: str, limits: Limits, budget: ValueBudget):
        self.loader = loader
        self.file = file
        self.limits = limits
        self.budget = budget
        self.errors: list[TreeError] = []
        self.anchors: dict[str, _Anchored] = {}
        self.count = 0  # values read in this file, aliases expanded
        self.plain_values: dict[str, Any] = {}  # plain scalars already read: most repeat

    def error(self, loc: Location, message: str) -> None:
        self.errors.append(TreeError(loc, message))
        if len(self.errors) >= self.limits.errors:
            self.stop(loc, f"stopped reading after {self.limits.errors} problems")

    def stop(self, loc: Location, message: str) -> None:
        self.errors.append(TreeError(loc, message))
        raise _Stop

    def compose(self) -> Located | None:
        try:
            return self._compose()
        except _Stop:
            return None
        finally:
            self.budget.left -= self.count

    def _over_budget(self, loc: Location) -> None:
        self.stop(
            loc,
            f"more than {self.limits.values:,} YAML values (aliases counted expanded);"
            " the limit keeps loading bounded",
        )

    def _compose(self) -> Located | None:
        """The document's root value. The loop is written out, its state in local names:
        it runs once per event, five times per node of a tree."""
        get_event = self.loader.get_event
        new_location = tuple.__new__  # Location(...) without its keyword handling
        plain_values = self.plain_values
        anchors = self.anchors
        file = self.file
        depth_limit = self.limits.depth
        budget = self.budget.left
        stack: list[_Open] = []
        root: Located | None = None
        documents = 0
        count = 0  # values read, aliases expanded; kept in self.count on the way out
        try:
            while True:
                event = get_event()
                kind = type(event)
                mark = event.start_mark
                if kind is yaml.ScalarEvent:
                    loc = new_location(Location, (file, mark.line + 1, mark.column + 1))
                    count += 1
                    if count > budget:
                        self._over_budget(loc)
                    value = _UNREADABLE
                    if event.tag is None and event.implicit[0]:
                        value = plain_values.get(event.value, _UNREADABLE)
                    if value is _UNREADABLE:
                        value = self._scalar(event, loc)
                    readable = value is not _UNREADABLE
                    done = Located(value if readable else None, loc, _NO_KEYS, readable)
                    if event.anchor is not None:
                        anchors[event.anchor] = _Anchored(done, 1, 0)
                    height = 0
                elif kind is yaml.MappingStartEvent or kind is yaml.SequenceStartEvent:
                    loc = new_location(Location, (file, mark.line + 1, mark.column + 1))
                    if len(stack) >= depth_limit:
                        self.stop(loc, f"nested deeper than the limit of {depth_limit} levels")
                    count += 1
                    if count > budget:
                        self._over_budget(loc)
                    is_map = kind is yaml.MappingStartEvent
                    if event.tag is not None:
                        self._check_collection_tag(event, is_map, loc)
                    opened = Located({}, loc, {}) if is_map else Located([], loc, _NO_KEYS)
                    stack.append(_Open(opened, is_map, event.anchor, count - 1))
                    continue
                elif kind is yaml.MappingEndEvent or kind is yaml.SequenceEndEvent:
                    closed = stack.pop()
                    done, height, readable = closed.located, closed.height, True
                    if closed.anchor is not None:
                        values = count - closed.values_before
                        anchors[closed.anchor] = _Anchored(done, values, height)
                elif kind is yaml.AliasEvent:
                    loc = new_location(Location, (file, mark.line + 1, mark.column + 1))
                    done, height = self._alias(event.anchor, len(stack), loc)
                    readable = done.readable
                    count += anchors[event.anchor].values if readable else 0
                    if count > budget:
                        self._over_budget(loc)
                elif kind is yaml.DocumentStartEvent:
                    documents += 1
                    if documents > 1:
                        where = Location(file, mark.line + 1, mark.column + 1)
                        self.stop(where, "a second YAML document ('---'): a file holds one")
                    continue
                elif kind is yaml.StreamEndEvent:
                    return root
                else:  # stream start, document end
                    continue
                # the value is done: into the mapping or list that holds it
                if not stack:
                    root = done
                    continue
                parent = stack[-1]
                if height >= parent.height:
                    parent.height = height + 1
                if not parent.is_map:
                    parent.located.value.append(done)
                elif parent.key is _NO_KEY:
                    parent.key = self._key(parent.located, done) if readable else _BAD_KEY
                    parent.key_loc = done.loc
                else:
                    if parent.key is not _BAD_KEY:
                        parent.located.value[parent.key] = done
                        parent.located.key_locs[parent.key] = parent.key_loc
                    parent.key = _NO_KEY
        finally:
            self.count = count

    def _alias(self, anchor: str, depth: int, loc: Location) -> tuple[Located, int]:
        """The value an alias repeats, and its height; unknown anchors are errors."""
        anchored = self.anchors.get(anchor)
        if anchored is None:
            self.error(
                loc,
                f"alias '*{anchor}' names no anchor before it (an alias may not point into"
                " the value that holds it)",
            )
            return Located(None, loc, readable=False), 0
        if depth + anchored.height > self.limits.depth:
            self.stop(
                loc, f"alias '*{anchor}' nests deeper than the limit of {self.limits.depth} levels"
            )
        return anchored.located, anchored.height

    def _key(self, mapping: Located, key: Located) -> Any:
        if isinstance(key.value, (dict, list)):
            self.error(key.loc, "mapping keys must be plain names")
            return _BAD_KEY
        name = str(key.value)
        first = mapping.key_locs.get(name)
        if first is not None:
            self.error(key.loc, f"duplicate key '{name}' (first at line {first.line})")
            return _BAD_KEY
        return name

    def _scalar(self, event: yaml.ScalarEvent, loc: Location) -> Any:
        text = event.value
        if len(text) > self.limits.string_chars:
            self.error(
                loc,
                f"a string of {len(text):,} characters; the limit is {self.limits.string_chars:,}",
            )
            return _UNREADABLE
        tag = event.tag
        if tag is None or tag == "!":  # its type is read from the text, as PyYAML does
            plain = event.implicit[0]
            known = self.plain_values.get(text, _UNREADABLE) if plain else _UNREADABLE
            if known is not _UNREADABLE:
                return known
            tag = self.loader.resolve(yaml.ScalarNode, text, event.implicit)
            value = self._construct(tag, event, loc)
            if plain and value is not _UNREADABLE:
                self.plain_values[text] = value  # immutable: str, int, float, bool, None, date
            return value
        if tag not in _SCALAR_TAGS:
            self.error(loc, _tag_message(tag))
            return _UNREADABLE
        return self._construct(tag, event, loc)

    def _construct(self, tag: str, event: yaml.ScalarEvent, loc: Location) -> Any:
        text = event.value
        if tag == _STR:
            return text
        construct = SafeConstructor.yaml_constructors.get(tag)
        if tag not in _SCALAR_TAGS or construct is None:
            if tag == _CORE + "merge":
                self.error(loc, "merge keys ('<<') are not supported: write the keys out")
            else:
                self.error(
                    loc, f"cannot read {brief(text)} as a value: quote it to make it a string"
                )
            return _UNREADABLE
        node = yaml.ScalarNode(tag, text, event.start_mark, event.end_mark, event.style)
        try:
            return construct(self.loader, node)
        except (ConstructorError, ValueError, OverflowError) as error:
            if tag == _CORE + "int" and len(text) > 4300:  # as many digits as Python reads
                problem = "too many digits for a whole number"
            else:
                problem = getattr(error, "problem", None) or str(error)
            self.error(loc, f"cannot read value '{text[:40]}': {problem}")
            return _UNREADABLE

    def _check_collection_tag(self, event: Any, is_map: bool, loc: Location) -> None:
        tag = event.tag
        if tag is None or tag == "!" or tag == (_MAP if is_map else _SEQ):
            return
        self.error(loc, _tag_message(tag))


def _tag_message(tag: str) -> str:
    shown = "!!" + tag.removeprefix(_CORE) if tag.startswith(_CORE) else tag
    return (
        f"unknown tag '{shown[:80]}': only plain values are read (numbers, strings, lists and"
        " mappings), no tags"
    )

"""What one load of a tree (or settings) file may hold, so that no input can make loading
hang, exhaust memory or overflow the stack: each limit is checked while reading, before the
work it bounds has grown past it. docs/trees.md states them and why each is where it is.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Limits:
    """The bounds of one load; a load that passes one is refused with its position."""

    file_bytes: int = 1 << 20  # one file, read before parsing (1 MiB: trees are a few KiB)
    depth: int = 200  # nesting of mappings and lists in a file (aliases expanded)
    values: int = 200_000  # YAML values in a load, all files; an alias counts what it copies
    string_chars: int = 10_000  # one string: a key, a value, a description
    import_depth: int = 16  # files importing files importing files
    tree_nodes: int = 25_000  # nodes in a load's trees; in the main tree, subtrees expanded
    tree_depth: int = 100  # nesting of the main tree's nodes; a subtree use is a level
    errors: int = 100  # problems reported before a load gives up

    def __post_init__(self) -> None:
        for name, value in self.__dict__.items():
            if not isinstance(value, int) or isinstance(value, bool) or value < 1:
                raise ValueError(f"limit '{name}' must be a whole number of at least 1")


LIMITS = Limits()

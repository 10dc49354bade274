"""Malformed trees for fuzzing trrg-validate, and one validation of each in-process.

Two generators of cases (hypothesis strategies), each a file's bytes and where it is
written:

- grammar-aware: random trees built from the node catalogue (every node type, its
  parameters drawn from their declarations: kinds, ranges, choices, units, blackboard
  keys; composites, decorators and subtrees), then mutated as a structure (keys deleted,
  values replaced, types misspelt, unknown keys...) and, for some, as bytes;
- byte-level: a shipped tree of trees/ with a few mutations: bits flipped, lines deleted,
  duplicated, swapped or re-indented, the text cut short, and tokens inserted (flow
  brackets, anchors and aliases, `!!python/object` tags, control characters, bytes that
  are not UTF-8, document markers, numbers too large for a float...).

tests/test_fuzz_trees.py runs a bounded, deterministic number of each; bench/fuzz_trees.py
runs many more and counts the outcomes.
"""

from __future__ import annotations

import contextlib
import copy
import io
import shutil
import string
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml
from hypothesis import strategies as st

from trrg_bt.hooks import manager
from trrg_bt.tools.cli import validate_main
from trrg_bt.tree.document import Catalogue
from trrg_bt.tree.params import ParamSpec

ROOT = Path(__file__).resolve().parents[1]
TREES = ROOT / "trees"
SHIPPED = sorted(p.relative_to(TREES) for p in TREES.rglob("*.yaml"))
CASE_NAME = "fuzz_case.yaml"

# What byte-level mutations insert: YAML's structure, its dangerous corners, and bytes a
# text editor or a bad copy can leave in a file.
TOKENS: tuple[bytes, ...] = (
    b"{",
    b"}",
    b"[",
    b"]",
    b": ",
    b"- ",
    b"? ",
    b"&a ",
    b"*a",
    b" *a ",
    b"&a [*a, *a, *a, *a]",
    b"<<: *a\n",
    b"!!python/object:os.system ",
    b'!!python/object/apply:os.system ["true"] ',
    b"!!binary ",
    b"!!set ",
    b"!local ",
    b"|",
    b">-",
    b'"',
    b"'",
    b"#",
    b"{{key}}",
    b"{/key}",
    b".nan",
    b"-.inf",
    b"1.0e999",
    b"9" * 400,
    b"9" * 5000,
    b"---\n",
    b"...\n",
    b"%YAML 1.1\n",
    b"%TAG ! tag:yaml.org,2002:\n",
    b"\t",
    b"\r",
    b"\x00",
    b"\x07",
    b"\x1b[31m",
    b"\x7f",
    b"\xff",
    b"\xc3",
    b"\xe2\x80",
    b"\xef\xbb\xbf",
    "\u2028".encode(),
    "\u00e9".encode(),
    b"~",
    b"=",
    b"@",
    b"`",
    b"%",
    b"\\",
)

# What structural mutations put in place of a value.
ODD_VALUES = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(-(10**30), 10**30),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=12),
    st.sampled_from(["", "{missing}", "{/hand/state}", "90 deg/s", "5 parsecs", "1e999", "A"]),
    st.lists(st.integers(-5, 5), max_size=4),
    st.builds(dict),  # a new one each time: edits change what they are given
    st.builds(lambda: {"sequence": {"children": []}}),
)


# --- grammar-aware cases ------------------------------------------------------------------
def _number(spec: ParamSpec, whole: bool) -> st.SearchStrategy[Any]:
    low, high = spec.range or (None, None)
    low = -100.0 if low is None else low
    high = low + 200.0 if high is None else high
    if whole:
        first = int(low) if low == int(low) else int(low) + 1
        return st.integers(first, max(first, int(high)))
    number = st.floats(low, high, allow_nan=False, allow_infinity=False)
    if spec.unit is None:
        return number
    return st.one_of(number, number.map(lambda v: f"{v!r} {spec.unit}"))


def _item(kind: str | None, spec: ParamSpec) -> st.SearchStrategy[Any]:
    if kind in ("float", "int"):
        return _number(spec, kind == "int")
    if kind == "bool":
        return st.booleans()
    return st.text(string.ascii_lowercase, min_size=1, max_size=6)


def param_value(spec: ParamSpec) -> st.SearchStrategy[Any]:
    """A value for a parameter as its declaration describes it."""
    if spec.choices is not None:
        value = st.sampled_from(spec.choices)
    elif spec.kind in ("float", "int", "bool", "str"):
        value = _item(spec.kind, spec)
    elif spec.kind == "vector":
        value = st.lists(_number(spec, False), min_size=spec.length, max_size=spec.length)
    else:
        value = st.lists(_item(spec.item_kind, spec), max_size=3)
    if spec.optional:
        value = st.one_of(st.none(), value)
    return value


def _params(
    specs: tuple[ParamSpec, ...], keys: tuple[str, ...] = (), refs: bool = False
) -> st.SearchStrategy:
    """A node body: every required parameter and some of the others; with `refs`, now and
    then one read from the blackboard (`{name}`); `keys` name blackboard keys."""
    required, optional = {}, {}
    for spec in specs:
        value = st.sampled_from(["done", "status"]) if spec.name in keys else param_value(spec)
        if refs:
            value = st.one_of(value, st.just("{" + spec.name + "}"))
        (required if spec.required else optional)[spec.name] = value
    return st.fixed_dictionaries(required, optional=optional)


def _leaf(catalogue: Catalogue, name: str) -> st.SearchStrategy[dict]:
    cls = catalogue.leaves[name]
    return _params(cls.param_specs(), refs=True).map(lambda body: {name: body})


def _control(catalogue: Catalogue, name: str, child: st.SearchStrategy) -> st.SearchStrategy:
    control = catalogue.controls[name]
    structural = st.lists(child, min_size=1, max_size=4) if control.kind == "composite" else child
    key = "children" if control.kind == "composite" else "child"
    body = st.tuples(_params(control.param_specs(), control.key_params), structural)
    return body.map(lambda pair: {name: {**pair[0], key: pair[1]}})


def tree_node(catalogue: Catalogue, subtree_ids: tuple[str, ...] = ()) -> st.SearchStrategy:
    """A random node of the catalogue's types, nested up to a few levels."""
    leaves = st.sampled_from(sorted(catalogue.leaves)).flatmap(lambda n: _leaf(catalogue, n))
    if subtree_ids:
        uses = st.sampled_from(subtree_ids).map(lambda i: {"subtree": {"id": i}})
        leaves = st.one_of(leaves, uses)
    return st.recursive(
        leaves,
        lambda child: st.sampled_from(sorted(catalogue.controls)).flatmap(
            lambda n: _control(catalogue, n, child)
        ),
        max_leaves=12,
    )


def tree_document(catalogue: Catalogue) -> st.SearchStrategy[dict]:
    """A whole tree file: a main tree using a helper tree, and blackboard defaults for the
    `{key}`s its nodes may read."""
    specs = {s.name: s for cls in catalogue.leaves.values() for s in cls.param_specs()}
    blackboard = st.fixed_dictionaries(
        {}, optional={name: param_value(spec) for name, spec in sorted(specs.items())}
    )
    return st.builds(
        lambda main, helper, defaults: {
            "version": 1,
            "main": "main",
            "blackboard": defaults,
            "trees": {"main": main, "helper": helper},
        },
        tree_node(catalogue, ("helper", "main", "nowhere")),
        tree_node(catalogue),
        blackboard,
    )


@dataclass(frozen=True)
class Edit:
    """One structural mutation, at the `where`-th place of a document (in walk order)."""

    kind: str  # delete | replace | add_key | misspell | duplicate | wrap
    where: int
    value: Any = None


EDITS = st.builds(
    Edit,
    st.sampled_from(["delete", "replace", "add_key", "misspell", "duplicate", "wrap"]),
    st.integers(0, 10**6),
    ODD_VALUES,
)


def _places(document: Any) -> list[tuple[Any, Any]]:
    """Every (container, key or index) of a document, in walk order."""
    places, pending = [], [document]
    while pending:
        container = pending.pop()
        keys = list(container) if isinstance(container, dict) else range(len(container))
        for key in keys:
            places.append((container, key))
            if isinstance(container[key], (dict, list)):
                pending.append(container[key])
    return places


def edited(document: dict, edits: list[Edit]) -> dict:
    """A copy of `document` with `edits` applied, each at the place its number picks (a
    copy: an edit that put a value in two places and changed it there would otherwise
    change the drawn values, and the next cases with them)."""
    document = copy.deepcopy(document)
    for edit in edits:
        places = _places(document)
        if not places:
            break
        container, key = places[edit.where % len(places)]
        if edit.kind == "delete":
            del container[key]
        elif edit.kind == "replace":
            container[key] = edit.value
        elif edit.kind == "add_key" and isinstance(container, dict):
            container[f"extra_{edit.where % 7}"] = edit.value
        elif edit.kind == "misspell" and isinstance(container, dict) and isinstance(key, str):
            container[key[:-1] or "x"] = container.pop(key)
        elif edit.kind == "duplicate" and isinstance(container, list):
            container.insert(key, container[key])
        elif edit.kind == "wrap":
            container[key] = [container[key]]
    return document


def grammar_cases(catalogue: Catalogue) -> st.SearchStrategy[tuple[bytes, Path]]:
    """(file bytes, where to write it) of a random tree, mutated as a structure and for some
    also as bytes."""
    text = st.builds(
        lambda doc, edits, flow: yaml.safe_dump(
            edited(doc, edits), sort_keys=False, default_flow_style=flow
        ).encode(),
        tree_document(catalogue),
        st.lists(EDITS, max_size=3),
        st.sampled_from([False, None]),
    )
    cases = st.tuples(text, st.lists(BYTE_EDITS, max_size=2)).map(
        lambda pair: mutated_bytes(pair[0], pair[1])
    )
    return cases.map(lambda data: (data, Path(CASE_NAME)))


# --- byte-level cases ---------------------------------------------------------------------
@dataclass(frozen=True)
class ByteEdit:
    """One byte-level mutation at the place `where` picks, of `amount` (bits, spaces...)."""

    kind: str  # flip | delete_line | duplicate_line | swap_lines | reindent | insert | cut
    where: int
    amount: int
    token: bytes = b""


BYTE_EDITS = st.builds(
    ByteEdit,
    st.sampled_from(
        ["flip", "delete_line", "duplicate_line", "swap_lines", "reindent", "insert", "cut"]
    ),
    st.integers(0, 10**6),
    st.integers(0, 7),
    st.sampled_from(TOKENS),
)


def mutated_bytes(data: bytes, edits: list[ByteEdit]) -> bytes:
    """`data` with each edit applied in turn."""
    for edit in edits:
        if edit.kind == "flip" and data:
            i = edit.where % len(data)
            data = data[:i] + bytes([data[i] ^ (1 << edit.amount)]) + data[i + 1 :]
        elif edit.kind == "insert":
            i = edit.where % (len(data) + 1)
            data = data[:i] + edit.token + data[i:]
        elif edit.kind == "cut":
            data = data[: edit.where % (len(data) + 1)]
        else:
            lines = data.split(b"\n")
            i = edit.where % len(lines)
            if edit.kind == "delete_line":
                del lines[i]
            elif edit.kind == "duplicate_line":
                lines.insert(i, lines[i])
            elif edit.kind == "swap_lines":
                j = (i + 1 + edit.amount) % len(lines)
                lines[i], lines[j] = lines[j], lines[i]
            elif edit.amount % 2:  # re-indent: deeper
                lines[i] = b" " * (edit.amount + 1) + lines[i]
            else:  # shallower
                lines[i] = lines[i][edit.amount + 1 :] if lines[i].startswith(b" ") else lines[i]
            data = b"\n".join(lines)
    return data


def byte_cases() -> st.SearchStrategy[tuple[bytes, Path]]:
    """(file bytes, where to write it) of a shipped tree with one to four mutations; it is
    written beside the original, so its imports still resolve."""
    return st.builds(
        lambda shipped, edits: (
            mutated_bytes((TREES / shipped).read_bytes(), edits),
            shipped.parent / CASE_NAME,
        ),
        st.sampled_from(SHIPPED),
        st.lists(BYTE_EDITS, min_size=1, max_size=4),
    )


# --- running a case -----------------------------------------------------------------------
@dataclass(frozen=True)
class Outcome:
    code: int
    cpu_s: float
    output: str  # stdout and stderr together


def copy_of_trees(directory: Path) -> Path:
    """The shipped trees copied under `directory`, for cases to be written among them."""
    copied = directory / "trees"
    if not copied.exists():
        shutil.copytree(TREES, copied)
    return copied


@contextlib.contextmanager
def plugins_loaded_once() -> Iterator[None]:
    """trrg-validate with the plugins loaded once for all cases: the fuzz is of the trees,
    and loading the plugins would take most of each case's time."""
    plugins = manager.load_plugins()
    real = manager.load_plugins
    manager.load_plugins = lambda *args, **kwargs: plugins
    try:
        yield
    finally:
        manager.load_plugins = real


def validate_case(data: bytes, where: Path, trees_copy: Path) -> Outcome:
    """Write the case among the copied trees and run trrg-validate on it, in-process."""
    path = trees_copy / where
    path.write_bytes(data)
    output = io.StringIO()
    started = time.process_time()
    with contextlib.redirect_stdout(output), contextlib.redirect_stderr(output):
        code = validate_main([str(path)])
    return Outcome(code, time.process_time() - started, output.getvalue())


def describe(data: bytes, outcome: Outcome) -> str:
    """What a failing case printed and the file that made it, for the test's report."""
    shown = data if len(data) < 4000 else data[:4000] + b"...(cut)"
    return (
        f"exit {outcome.code} after {outcome.cpu_s:.3f} s CPU\n--- output:\n{outcome.output}"
        f"--- file ({len(data)} bytes):\n{shown!r}"
    )

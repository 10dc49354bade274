"""Every malformed input to trrg-validate (and to the hardware file's loader) exits 2 with
`file:line:col` where there is a position and the node path where there is one, never a
traceback or a Python exception's name, within 1 s of CPU and bounded memory; the limits
of docs/trees.md are enforced before the work they bound grows.

The inputs are those that once crashed or hung it (issue 16): bytes that are not UTF-8,
control characters, unknown tags, a "billion laughs" of aliases, trees nested 5,000 deep,
numbers a parameter cannot take, and the rest of the list.
"""

from __future__ import annotations

import os
import threading
import time
import tracemalloc
from pathlib import Path

import pytest
import yaml

from trrg_bt.drivers.hardware.config import HardwareSettings, load_hardware
from trrg_bt.errors import TreeErrors
from trrg_bt.tools.cli import tree_main, validate_main
from trrg_bt.tree import yaml_source
from trrg_bt.tree.document import Catalogue
from trrg_bt.tree.limits import LIMITS, Limits
from trrg_bt.tree.loader import load
from trrg_bt.tree.settings_file import load_settings

TREES = Path(__file__).resolve().parents[1] / "trees"
HEAD = "version: 1\nmain: m\ntrees:\n  m:\n"
EXCEPTION_NAMES = ("UnicodeDecodeError", "ReaderError", "ConstructorError", "RecursionError")
CPU_S = 1.0
MEMORY_BYTES = 64 << 20


def validate(tmp_path: Path, data: str | bytes, capsys, *args: str, name="t.yaml"):
    """(exit code, stderr, CPU seconds) of trrg-validate on `data` written to `name`."""
    path = tmp_path / name
    path.write_bytes(data if isinstance(data, bytes) else data.encode())
    capsys.readouterr()
    started = time.process_time()
    code = validate_main([str(path), *args])
    cpu_s = time.process_time() - started
    err = capsys.readouterr().err
    return code, err.replace(f"{tmp_path}/", ""), cpu_s


def refused(tmp_path, data, capsys, *args, name="t.yaml") -> str:
    """stderr of a refusal that is quick, clean and exit 2."""
    code, err, cpu_s = validate(tmp_path, data, capsys, *args, name=name)
    assert code == 2, err
    assert "Traceback" not in err and not any(n in err for n in EXCEPTION_NAMES), err
    assert cpu_s < CPU_S, f"{cpu_s:.2f} s CPU: {err}"
    return err


def peak_memory(action) -> int:
    """Bytes allocated at most while `action()` runs."""
    tracemalloc.start()
    try:
        action()
        return tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


@pytest.fixture(autouse=True)
def plugins_loaded(capsys):
    validate_main([str(TREES / "tutorial" / "t01_sequence.yaml")])  # imports, once
    capsys.readouterr()


# --- bytes and characters -----------------------------------------------------------------
def test_bytes_that_are_not_utf8_are_refused_at_their_position(tmp_path, capsys):
    data = (HEAD + "    wait: {duration_s: 1}  # caf\xe9\n").encode("latin-1")
    err = refused(tmp_path, data, capsys)
    assert "t.yaml:5:33: not UTF-8 text: byte 0xe9 (save the file as UTF-8)" in err


@pytest.mark.parametrize("char", ["\x00", "\x07", "\x1b", "\x7f", "\ufffe"])
def test_control_characters_are_refused_at_their_position(tmp_path, capsys, char):
    err = refused(tmp_path, HEAD + f"    wait: {{duration_s: 1{char}}}\n", capsys)
    assert "t.yaml:5:25: a " in err and f"(U+{ord(char):04X}) is not allowed" in err


def test_a_byte_order_mark_and_crlf_line_ends_are_read(tmp_path, capsys):
    text = "\ufeff" + (HEAD + "    wait: {duration_s: 1}\n").replace("\n", "\r\n")
    assert validate(tmp_path, text, capsys)[0] == 0


# --- tags -----------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "tag",
    [
        "!!python/object:os.system",
        '!!python/object/apply:os.system ["touch made"]',
        "!!python/name:os.system",
        "!!binary",
        "!!set",
        "!local",
    ],
)
def test_unknown_tags_are_refused_and_nothing_is_constructed(tmp_path, capsys, tag, monkeypatch):
    monkeypatch.chdir(tmp_path)
    err = refused(tmp_path, HEAD + f"    wait: {{duration_s: {tag} 1}}\n", capsys)
    assert "t.yaml:5:24: unknown tag '!" in err
    assert "may not be null" not in err  # the value's one error is the tag
    assert not (tmp_path / "made").exists()


def test_a_tag_on_a_key_or_a_node_is_refused_too(tmp_path, capsys):
    on_key = refused(tmp_path, HEAD + "    wait: {!!python/object:os.system k: 1}\n", capsys)
    assert "t.yaml:5:12: unknown tag '!!python/object:os.system'" in on_key
    on_node = refused(tmp_path, HEAD + "    !!omap {wait: {duration_s: 1}}\n", capsys)
    assert "t.yaml:5:5: unknown tag '!!omap'" in on_node


def test_merge_keys_and_a_second_document_are_refused(tmp_path, capsys):
    merge = HEAD + "    wait: {<<: {duration_s: 1}}\n"
    assert "t.yaml:5:12: merge keys ('<<') are not supported" in refused(tmp_path, merge, capsys)
    second = HEAD + "    wait: {duration_s: 1}\n---\nversion: 1\n"
    assert "t.yaml:6:1: a second YAML document" in refused(tmp_path, second, capsys)


# --- aliases --------------------------------------------------------------------------------
def billion_laughs(levels: int = 9) -> str:
    lines = ['a0: &a0 ["lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol"]']
    for level in range(1, levels):
        lines.append(f"a{level}: &a{level} [" + ", ".join([f"*a{level - 1}"] * 9) + "]")
    return "\n".join(lines) + f"\n{HEAD}    wait: {{duration_s: 1}}\n"


def test_a_billion_laughs_stops_at_the_value_limit_quickly_and_in_little_memory(tmp_path, capsys):
    err = refused(tmp_path, billion_laughs(), capsys)
    assert "t.yaml:6:15: more than 200,000 YAML values (aliases counted expanded)" in err
    assert peak_memory(lambda: validate(tmp_path, billion_laughs(), capsys)) < MEMORY_BYTES


def test_aliases_within_the_limits_are_read_as_copies(tmp_path, capsys):
    text = (
        "version: 1\nmain: m\nblackboard: {a: &speed 2.0, b: *speed}\ntrees:\n"
        "  m: {roll: {finger: A, speed_rad_s: *speed, duration_s: 0.1}}\n"
    )
    assert validate(tmp_path, text, capsys)[0] == 0


def test_aliases_that_point_nowhere_or_nest_too_deep_are_refused(tmp_path, capsys):
    undefined = HEAD + "    wait: {duration_s: *nowhere}\n"
    assert "t.yaml:5:24: alias '*nowhere' names no anchor" in refused(tmp_path, undefined, capsys)
    deep = "x: &deep " + "[" * 150 + "]" * 150 + "\ny: " + "[" * 100 + "*deep" + "]" * 100
    assert "t.yaml:2:104: alias '*deep' nests deeper than the limit of 200 levels" in refused(
        tmp_path, deep, capsys
    )


# --- nesting and size -----------------------------------------------------------------------
def test_a_tree_nested_5000_deep_is_refused_without_recursion(tmp_path, capsys):
    nested = "{inverter: {child: " * 5000 + "wait" + "}}" * 5000
    err = refused(tmp_path, HEAD + "    " + nested + "\n", capsys)
    assert "t.yaml:5:1886: nested deeper than the limit of 200 levels" in err
    lists = refused(tmp_path, HEAD + "    " + "[" * 5000 + "]" * 5000 + "\n", capsys)
    assert "t.yaml:5:" in lists and "nested" in lists
    block, indent = [HEAD.rstrip("\n")], "    "
    for _ in range(150):
        block += [f"{indent}inverter:", f"{indent}  child:"]
        indent += "    "
    err = refused(tmp_path, "\n".join([*block, indent + "wait"]) + "\n", capsys)
    assert "nested deeper than the limit of 200 levels" in err


def test_a_file_over_the_size_limit_is_refused_before_it_is_parsed(tmp_path, capsys):
    text = HEAD + "    wait: {duration_s: 1}\n" + "# padding\n" * 120_000
    assert "t.yaml:1:1: the file is larger than the limit of 1,048,576 bytes" in refused(
        tmp_path, text, capsys
    )


def test_more_values_than_the_limit_are_refused_as_they_are_read(tmp_path, capsys):
    text = HEAD + "    wait: {duration_s: 1}\nblackboard: {many: [" + "1," * 300_000 + "1]}\n"
    err = refused(tmp_path, text, capsys)
    assert "more than 200,000 YAML values" in err
    assert peak_memory(lambda: validate(tmp_path, text, capsys)) < MEMORY_BYTES


def test_more_nodes_than_the_limit_are_refused_as_they_are_read(tmp_path, capsys):
    text = HEAD + "    sequence:\n      children:\n" + "        - stop_rollers\n" * 30_000
    err = refused(tmp_path, text, capsys)
    assert "t.yaml:25006:11: [m] the trees hold more than 25,000 nodes" in err


def test_a_string_over_the_length_limit_is_refused_at_its_position(tmp_path, capsys):
    text = HEAD + '    wait: {duration_s: "' + "1" * 20_000 + '"}\n'
    err = refused(tmp_path, text, capsys)
    assert "t.yaml:5:24: a string of 20,000 characters; the limit is 10,000" in err


def test_a_long_string_that_is_no_quantity_is_refused_in_linear_time(tmp_path, capsys):
    text = HEAD + '    wait: {duration_s: "' + "1" * 9_000 + 'x!"}\n'
    assert "[m] 'duration_s' expects a number in s" in refused(tmp_path, text, capsys)


def test_many_problems_stop_at_the_error_limit(tmp_path, capsys):
    text = HEAD + "    wait: {duration_s: 1}\n" + "".join(f"extra{i}: 1\n" for i in range(300))
    err = refused(tmp_path, text, capsys)
    assert err.count("unknown top-level key") == LIMITS.errors
    assert "stopped after 100 problems: fix these and load again" in err


# --- subtrees -------------------------------------------------------------------------------
def subtree_chain(length: int) -> str:
    lines = ["version: 1", "main: t0", "trees:"]
    lines += [
        f"  t{i}: {{inverter: {{child: {{subtree: {{id: t{i + 1}}}}}}}}}" for i in range(length)
    ]
    return "\n".join([*lines, f"  t{length}: {{wait: {{duration_s: 0.01}}}}"]) + "\n"


def test_a_subtree_chain_deeper_than_the_limit_is_refused_before_it_is_built(tmp_path, capsys):
    err = refused(tmp_path, subtree_chain(3000), capsys)
    assert "t.yaml:4:3: [t0] tree 't0' nests 6001 levels deep with its subtrees expanded" in err


def test_a_tree_at_the_depth_limit_builds_and_prints(tmp_path, capsys):
    assert validate(tmp_path, subtree_chain(49), capsys)[0] == 0  # 99 levels
    assert tree_main([str(tmp_path / "t.yaml")]) == 0
    assert capsys.readouterr().out.count("inverter") == 49


def test_subtrees_that_double_at_each_level_are_refused_before_they_are_built(tmp_path, capsys):
    lines = ["version: 1", "main: t0", "trees:"]
    for i in range(40):
        use = f"{{subtree: {{id: t{i + 1}}}}}"
        lines.append(f"  t{i}: {{sequence: {{children: [{use}, {use}]}}}}")
    text = "\n".join([*lines, "  t40: {wait: {duration_s: 0.01}}"]) + "\n"
    err = refused(tmp_path, text, capsys)
    assert "[t0] tree 't0' has more than 25,000 nodes with its subtrees expanded" in err


def test_a_long_subtree_cycle_is_reported_briefly(tmp_path, capsys):
    lines = ["version: 1", "main: t0", "trees:"]
    lines += [f"  t{i}: {{subtree: {{id: t{(i + 1) % 2000}}}}}" for i in range(2000)]
    err = refused(tmp_path, "\n".join(lines) + "\n", capsys)
    assert "[t0] subtree cycle: t0 -> t1 -> t2 -> t3 -> t4 -> t5 -> (1,991 more) -> t1997" in err


# --- files and imports ----------------------------------------------------------------------
def test_a_directory_given_as_a_tree_or_an_import_is_refused(tmp_path, capsys):
    (tmp_path / "folder").mkdir()
    assert "'folder' is a directory, not a tree file" in refused_path(tmp_path / "folder", capsys)
    text = "version: 1\nmain: m\nimports: [folder]\ntrees:\n  m: {wait: {duration_s: 1}}\n"
    assert "t.yaml:3:11: imported file 'folder' is a directory" in refused(tmp_path, text, capsys)


def refused_path(path: Path, capsys) -> str:
    """stderr of trrg-validate refusing the file at `path`, its folder left out."""
    capsys.readouterr()
    assert validate_main([str(path)]) == 2
    return capsys.readouterr().err.replace(f"{path.parent}/", "")


def test_a_file_that_cannot_be_read_is_refused(tmp_path, capsys, monkeypatch):
    real_open = os.open

    def no_permission(path, *args, **kwargs):
        if str(path).endswith("locked.yaml"):
            raise PermissionError(13, "Permission denied")
        return real_open(path, *args, **kwargs)

    monkeypatch.setattr(yaml_source.os, "open", no_permission)
    err = refused(tmp_path, HEAD + "    wait: {duration_s: 1}\n", capsys, name="locked.yaml")
    assert "locked.yaml: cannot read tree file: permission denied" in err


def test_a_fifo_is_refused_without_waiting_for_a_writer(tmp_path):
    fifo = tmp_path / "pipe.yaml"
    os.mkfifo(fifo)
    outcome: list[BaseException] = []
    reader = threading.Thread(target=lambda: _load_into(fifo, outcome), daemon=True)
    reader.start()
    reader.join(timeout=5.0)
    if reader.is_alive():  # it waits for a writer: give it one so that the thread ends
        with open(fifo, "wb"):
            pass
        reader.join()
        pytest.fail("loading a FIFO waited for a writer")
    assert "pipe.yaml: cannot read tree file: not a regular file" in str(outcome[0])


def _load_into(path: Path, outcome: list[BaseException]) -> None:
    try:
        load(path, Catalogue({}))
    except TreeErrors as error:
        outcome.append(error)


def test_import_cycles_through_symlinks_and_symlink_loops_are_refused(tmp_path, capsys):
    (tmp_path / "a.yaml").write_text(
        "version: 1\nmain: m\nimports: [b_link.yaml]\ntrees:\n  m: {wait: {duration_s: 1}}\n"
    )
    (tmp_path / "b.yaml").write_text("version: 1\nimports: [a_link.yaml]\ntrees: {}\n")
    (tmp_path / "a_link.yaml").symlink_to("a.yaml")
    (tmp_path / "b_link.yaml").symlink_to("b.yaml")
    (tmp_path / "loop.yaml").symlink_to("loop.yaml")
    capsys.readouterr()
    assert validate_main([str(tmp_path / "a_link.yaml")]) == 2
    err = capsys.readouterr().err.replace(f"{tmp_path}/", "")
    assert "b.yaml:2:11: import cycle: a.yaml -> b.yaml -> a.yaml" in err
    text = "version: 1\nmain: m\nimports: [loop.yaml]\ntrees:\n  m: {wait: {duration_s: 1}}\n"
    err = refused(tmp_path, text, capsys)
    assert "t.yaml:3:11: imported file 'loop.yaml' cannot be found (a symlink loop?)" in err
    assert "symlink to nothing" in refused_path(tmp_path / "loop.yaml", capsys)


def test_imports_nested_deeper_than_the_limit_are_refused(tmp_path, capsys):
    for i in range(1, 20):
        (tmp_path / f"lib{i}.yaml").write_text(
            f"version: 1\nimports: [lib{i + 1}.yaml]\ntrees: {{}}\n"
        )
    (tmp_path / "lib20.yaml").write_text("version: 1\ntrees: {}\n")
    text = "version: 1\nmain: m\nimports: [lib1.yaml]\ntrees:\n  m: {wait: {duration_s: 1}}\n"
    err = refused(tmp_path, text, capsys)
    assert "lib15.yaml:2:11: imports nested more than 16 files deep" in err


# --- numbers --------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "value, shown",
    [
        (".nan", "nan"),
        (".inf", "inf"),
        ("-.inf", "-inf"),
        ("1.0e999", "inf"),
        ('"1e999 s"', "inf"),
        ("1" + "0" * 400, "1000000000"),  # a whole number past a float's range
    ],
)
def test_numbers_that_are_not_finite_are_refused_where_a_finite_one_is_needed(
    tmp_path, capsys, value, shown
):
    err = refused(tmp_path, HEAD + f"    wait: {{duration_s: {value}}}\n", capsys)
    assert f"t.yaml:5:24: [m] 'duration_s' expects a finite number in s, got {shown}" in err


def test_a_number_with_more_digits_than_python_reads_is_refused(tmp_path, capsys):
    err = refused(tmp_path, HEAD + "    wait: {duration_s: " + "9" * 5000 + "}\n", capsys)
    assert "t.yaml:5:24: cannot read value '9999" in err and "too many digits" in err


def test_items_of_vectors_and_lists_must_be_finite_numbers_too(tmp_path, capsys):
    vector = HEAD + "    move_linear: {offset_m: [0.0, .nan, 0.0], speed_m_s: 0.01}\n"
    assert "[m] 'offset_m' expects a finite number in m, got nan" in refused(
        tmp_path, vector, capsys
    )
    path = HEAD + "    screw_object: {waypoints_m: [0.01, .inf, x], pitch_m_per_rad: 0.01}\n"
    assert "[m] 'waypoints_m' expects a finite number in m, got inf" in refused(
        tmp_path, path, capsys
    )


def test_an_infinity_is_taken_where_the_range_names_it_and_nan_still_is_not(tmp_path, capsys):
    slide = HEAD + "    screw_object: {waypoints_m: [0.01], pitch_m_per_rad: .inf}\n"
    code, err, _ = validate(tmp_path, slide, capsys)
    assert code == 0, err
    nan = HEAD + "    screw_object: {waypoints_m: [0.01], pitch_m_per_rad: .nan}\n"
    assert "'pitch_m_per_rad' expects a finite number in m/rad, got nan" in refused(
        tmp_path, nan, capsys
    )
    backwards = HEAD + "    screw_object: {waypoints_m: [0.01], pitch_m_per_rad: -.inf}\n"
    assert "'pitch_m_per_rad' expects a finite number" in refused(tmp_path, backwards, capsys)


def test_a_pitch_is_a_length_per_angle_not_an_angle(tmp_path, capsys):
    def screw(pitch: str) -> str:
        return HEAD + "    screw_object: {waypoints_m: [0.01], pitch_m_per_rad: " + pitch + "}\n"

    code, err, _ = validate(tmp_path, screw('"5 mm/rad"'), capsys)
    assert code == 0, err
    assert (
        "'30 deg' is in deg, but this parameter is in m/rad (accepted: m/rad, mm/rad, mm/deg)"
        in refused(tmp_path, screw('"30 deg"'), capsys)
    )


# --- --set ------------------------------------------------------------------------------------
READS_KEY = "version: 1\nmain: m\nblackboard: {wait_s: 1.0}\ntrees:\n  m: {wait: {duration_s: '{wait_s}'}}\n"


@pytest.mark.parametrize(
    "value, message",
    [
        (
            "abc",
            "[m] value of {/wait_s} does not fit: 'duration_s' expects a number in s, got 'abc'",
        ),
        (".nan", "'duration_s' expects a finite number in s, got nan"),
        ("[1, 2", "--set wait_s: cannot read value '[1, 2': YAML syntax error"),
        (
            "!!python/object:os.system x",
            "--set wait_s: cannot read value '!!python/object:os.system x': unknown tag",
        ),
        ("*a", "--set wait_s: cannot read value '*a': alias '*a' names no anchor"),
        ("\x07", "--set wait_s: cannot read value '\\x07': a control character (U+0007)"),
    ],
)
def test_set_values_of_the_wrong_type_are_refused(tmp_path, capsys, value, message):
    assert message in refused(tmp_path, READS_KEY, capsys, "--set", f"wait_s={value}")


def test_a_billion_laughs_in_a_set_value_is_refused_quickly(tmp_path, capsys):
    levels = ["&a0 [1, 1, 1, 1, 1, 1, 1, 1, 1]"]
    levels += [f"&a{i} [" + ", ".join([f"*a{i - 1}"] * 9) + "]" for i in range(1, 9)]
    laughs = "[" + ", ".join(levels) + "]"
    err = refused(tmp_path, READS_KEY, capsys, "--set", f"wait_s={laughs}")
    assert "--set wait_s: cannot read value" in err and "more than 200,000 YAML values" in err


# --- the hardware file --------------------------------------------------------------------------
@pytest.mark.parametrize(
    "data, message",
    [
        (b"servo_bus: {port: \xff}\n", "hw.yaml:1:19: not UTF-8 text: byte 0xff"),
        (b"servo_bus: {port: a\x07}\n", "hw.yaml:1:20: a control character (U+0007)"),
        (b"servo_bus: !!python/object:os.system {}\n", "hw.yaml:1:12: unknown tag"),
        (billion_laughs().encode(), "more than 200,000 YAML values"),
        (b"servo_bus: " + b"[" * 5000 + b"]" * 5000, "nested"),
        (b"servo_bus: {port: x}\n" + b"#\n" * 600_000, "larger than the limit of 1,048,576 bytes"),
    ],
    ids=["not_utf8", "control", "tag", "laughs", "deep", "large"],
)
def test_the_hardware_file_is_read_with_the_same_checks(tmp_path, data, message):
    path = tmp_path / "hw.yaml"
    path.write_bytes(data)
    started = time.process_time()
    with pytest.raises(TreeErrors) as caught:
        load_hardware(path)
    assert time.process_time() - started < CPU_S
    assert any(message in str(e) for e in caught.value.errors), caught.value.errors


def test_a_directory_given_as_the_hardware_file_is_refused(tmp_path):
    with pytest.raises(TreeErrors, match="cannot read the settings file: it is a directory"):
        load_hardware(tmp_path)


def test_settings_files_take_limits_too(tmp_path):
    path = tmp_path / "hw.yaml"
    path.write_text("servo_bus: {port: " + "x" * 50 + "}\n")
    with pytest.raises(TreeErrors, match="a string of 50 characters; the limit is 10"):
        load_settings(path, HardwareSettings, Limits(string_chars=10))


# --- the reader agrees with PyYAML ------------------------------------------------------------
SHIPPED = sorted(TREES.rglob("*.yaml"))


@pytest.mark.parametrize("path", SHIPPED, ids=[p.name for p in SHIPPED])
def test_every_shipped_tree_reads_as_pyyaml_reads_it(path, monkeypatch):
    text = path.read_text()
    fast, errors = yaml_source.parse(text, path.name)
    assert not errors and fast.plain() == yaml.safe_load(text)
    monkeypatch.setattr(yaml_source, "_YamlLoader", yaml.SafeLoader)  # without libyaml
    slow, errors = yaml_source.parse(text, path.name)
    assert not errors and slow.plain() == fast.plain()
    assert _positions(slow) == _positions(fast)


def _positions(located) -> list[tuple[int, int]]:
    found, pending = [], [located]
    while pending:
        item = pending.pop()
        found.append((item.loc.line, item.loc.col))
        if item.is_map:
            found += [(loc.line, loc.col) for loc in item.key_locs.values()]
            pending += item.value.values()
        elif item.is_list:
            pending += item.value
    return found

"""trrg-validate on fuzzed trees: whatever the file holds, it exits 0, 1 or 2 (never 3, never
an exception) within 1 s of CPU. Deterministic (hypothesis derandomized, no example
database) and bounded to about a minute; bench/fuzz_trees.py runs the same generators for
long runs. A failure prints the command's output and the file that made it.
"""

from __future__ import annotations

import pytest
import tree_fuzzing
from hypothesis import HealthCheck, given, settings

from trrg_bt.hooks.manager import load_plugins
from trrg_bt.runtime.launch import catalogue

CASE_CPU_S = 1.0
FUZZ = settings(
    max_examples=600,
    derandomize=True,
    database=None,
    deadline=None,  # timed below in CPU seconds: wall time on a shared machine would flake
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)
CATALOGUE = catalogue(load_plugins())


@pytest.fixture(scope="module")
def trees_copy(tmp_path_factory):
    with tree_fuzzing.plugins_loaded_once():
        yield tree_fuzzing.copy_of_trees(tmp_path_factory.mktemp("fuzz"))


def check(case: tuple[bytes, object], trees_copy) -> None:
    data, where = case
    outcome = tree_fuzzing.validate_case(data, where, trees_copy)
    assert outcome.code in (0, 1, 2), tree_fuzzing.describe(data, outcome)
    assert "Traceback" not in outcome.output, tree_fuzzing.describe(data, outcome)
    assert outcome.cpu_s < CASE_CPU_S, tree_fuzzing.describe(data, outcome)


def test_random_trees_from_the_catalogue_then_mutated(trees_copy):
    @FUZZ
    @given(tree_fuzzing.grammar_cases(CATALOGUE))
    def run(case):
        check(case, trees_copy)

    run()


def test_byte_mutations_of_the_shipped_trees(trees_copy):
    @FUZZ
    @given(tree_fuzzing.byte_cases())
    def run(case):
        check(case, trees_copy)

    run()


def test_the_generators_reach_every_outcome_they_should(trees_copy):
    """Not all cases are refused at the first byte: some trees are valid (exit 0), most
    mutated ones are not (exit 2), so the fuzz reaches validation, not only parsing."""
    codes = set()

    @settings(FUZZ, max_examples=60)
    @given(tree_fuzzing.grammar_cases(CATALOGUE))
    def run(case):
        codes.add(tree_fuzzing.validate_case(*case, trees_copy).code)

    run()
    assert {0, 2} <= codes

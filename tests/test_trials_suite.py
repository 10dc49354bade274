"""trrg-trials --all: the suite file read like a tree (positions, did-you-mean), every task's
closed-loop tree and open-loop twins run on the same seeds, and the Markdown tables with
the paper's claims judged from the figures."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from outside_plugin import environment_with, install_plugin

from trrg_bt.errors import TreeErrors
from trrg_bt.tools.trials.command import trials_main
from trrg_bt.tools.trials.results import TrialResult, TrialsReport, judged_by
from trrg_bt.tools.trials.suite import (
    Row,
    RowChoice,
    Suite,
    SuiteClaim,
    SuiteTask,
    failure_kinds,
    judge_claims,
    load_suite,
    shared_runs,
    suite_rows,
)

BIN = Path(sys.executable).parent
ROOT = Path(__file__).parents[1]

# Succeeds on seeds not 1 mod 3 while the tree's `d` is under 0.2; else the object "drops".
JUDGE = """
from trrg_bt.hooks.specs import hookimpl
from trrg_bt.runtime.scoring import Scorer, Verdict


class Judge(Scorer):
    def __init__(self, seed, d):
        self.seed, self.d = seed, d

    def verdict(self):
        if self.d >= 0.2:
            return Verdict(False, None, f"dropped after {self.d:g} s")
        if self.seed % 3 == 1:
            return Verdict(False, None, "spun too slow: 3.1 rad/s")
        return Verdict(True, self.d, "held")


class Strict(Judge):
    def verdict(self):
        if self.seed == 0:
            return Verdict(False, None, "held crooked")
        return super().verdict()


@hookimpl
def trrg_register_scorers(scorers):
    scorers.add(
        "judge",
        lambda tree, backend: Judge(backend.options.seed, tree.initial_blackboard["/d"]),
    )
    scorers.add(
        "strict",
        lambda tree, backend: Strict(backend.options.seed, tree.initial_blackboard["/d"]),
    )
"""
TREE = "version: 1\nmain: t\nscorer: judge\nblackboard: {{d: {d}}}\ntrees:\n  t: {{wait: {{duration_s: '{{d}}'}}}}\n"
SUITE = """\
version: 1
trees_folder: trees
tuned_on_seeds: [0, 1]
tasks:
  - task: spin
    closed_loop: closed.yaml
    open_loop: [open.yaml]
claims:
  - claim: spins when it feels
    task: spin
    rate_at_least: 0.6
  - claim: drops when blind
    task: spin
    tree: open.yaml
    rate_at_most: 0.1
    failures_say: dropped
  - claim: spins every time
    task: spin
    rate_at_least: 0.9
    note: seed 1 is slow
"""


@pytest.fixture
def lab(tmp_path):
    site = install_plugin(tmp_path / "site", "judge", JUDGE)
    (tmp_path / "trees").mkdir()
    (tmp_path / "trees" / "closed.yaml").write_text(TREE.format(d=0.1))
    (tmp_path / "trees" / "open.yaml").write_text(TREE.format(d=0.3))
    suite = tmp_path / "suite.yaml"
    suite.write_text(SUITE)
    return site, suite


def test_all_runs_each_tree_on_the_same_seeds_and_writes_the_tables(lab, tmp_path):
    site, suite = lab
    markdown, saved = tmp_path / "results.md", tmp_path / "all.json"
    done = subprocess.run(
        [BIN / "trrg-trials", "--all", str(suite), "--backend", "mock", "--seeds", "3"]
        + ["--markdown", str(markdown), "--workers", "2", "--json", str(saved)],
        env=environment_with(site),
        capture_output=True,
        text=True,
        timeout=240,
    )
    assert done.returncode == 0, done.stdout + done.stderr
    assert "## spin: closed.yaml" in done.stdout and "## spin: open.yaml" in done.stdout
    text = markdown.read_text()
    assert f"trrg-trials --all {suite} --backend mock --seeds 3" in text
    assert "Seeds 0-2 on the nominal hand" in text
    row = next(line for line in text.splitlines() if line.startswith("| spin |"))
    cells = [c.strip() for c in row.strip("|").split("|")]
    # task, scene, closed tree, rate, untuned seeds (2 only), time, failures, open tree...
    assert cells[2:5] == ["`closed.yaml`", "2/3 = 67 % (21-94 %)", "1/1 = 100 % (21-100 %)"]
    assert cells[5] == "0.10 s" and cells[6] == "spun too slow (1)"
    assert cells[7:] == ["`open.yaml`", "0/3 = 0 % (0-56 %)", "dropped after N s (3)"]
    claims = {line.split("|")[1].strip(): line for line in text.splitlines() if "|" in line}
    assert "**reproduced**" in claims["spins when it feels"]
    assert "3 of 3 failures 'dropped'" in claims["drops when blind"]
    assert "**reproduced**" in claims["drops when blind"]
    assert "**not reproduced**" in claims["spins every time"]
    assert "seed 1 is slow" in claims["spins every time"]
    # the same tables again from the saved runs, with a later run of seed 1 that held
    later = json.loads(saved.read_text())
    later["command"] = "trrg-trials --all suite.yaml --seeds 1 --first-seed 1"
    for row in later["rows"]:
        row["trials"] = [t for t in row["trials"] if t["seed"] == 1]
        if row["suite_tree"] == "closed.yaml":
            row["trials"][0].update(success=True, detail="held", time_to_success_s=0.1)
    again = tmp_path / "again.md"
    (tmp_path / "later.json").write_text(json.dumps(later))
    args = ["--all", str(suite), "--from-json", str(saved), str(tmp_path / "later.json")]
    assert trials_main([*args, "--markdown", str(again)]) == 0
    text = again.read_text()
    assert "trrg-trials --all suite.yaml --seeds 1 --first-seed 1" in text
    assert "Seeds 0-2 on the nominal hand" in text and "Not every row" not in text
    assert "| `closed.yaml` | 3/3 = 100 % (44-100 %) |" in text
    # a run of one row on a seed the others did not run: the page says so
    more = json.loads((tmp_path / "later.json").read_text())
    more["rows"] = [row for row in more["rows"] if row["suite_tree"] == "closed.yaml"]
    for trial in more["rows"][0]["trials"]:
        trial["seed"] = 3
    (tmp_path / "more.json").write_text(json.dumps(more))
    args = [*args, str(tmp_path / "more.json")]
    assert trials_main([*args, "--markdown", str(again)]) == 0
    text = again.read_text()
    assert "Seeds 0-3 on the nominal hand" in text
    assert "Not every row ran all of them: its counts say how many." in text
    assert "| `closed.yaml` | 4/4 = 100 % (51-100 %) |" in text


def test_two_tasks_judging_one_tree_share_its_runs(lab, tmp_path):
    """A tree two tasks judge by their own scorers runs once per seed, both scorers
    watching each run; --open-loop-only runs the twins alone."""
    site, _ = lab
    suite = tmp_path / "shared.yaml"
    suite.write_text(
        "version: 1\ntrees_folder: trees\ntasks:\n"
        "  - {task: spin, closed_loop: closed.yaml, open_loop: [open.yaml]}\n"
        "  - {task: straight, closed_loop: closed.yaml, scorer: strict}\n"
    )
    saved = tmp_path / "shared.json"
    done = subprocess.run(
        [BIN / "trrg-trials", "--all", str(suite), "--backend", "mock", "--seeds", "3"]
        + ["--closed-loop-only", "--json", str(saved)],
        env=environment_with(site),
        capture_output=True,
        text=True,
        timeout=240,
    )
    assert done.returncode == 0, done.stdout + done.stderr
    assert done.stdout.count("\n## spin") == 1 and "## straight" not in done.stdout
    assert "## spin: closed.yaml, judged as spin and as straight" in done.stdout
    rows = {row["task"]: row for row in json.loads(saved.read_text())["rows"]}
    assert [row["scorer"] for row in rows.values()] == ["judge", "strict"]
    spin, straight = rows["spin"]["trials"], rows["straight"]["trials"]
    assert [t["success"] for t in spin] == [True, False, True]
    assert [t["success"] for t in straight] == [False, False, True]
    assert straight[0]["detail"] == "held crooked" and straight[1]["detail"].startswith("spun")
    assert [t["wall_time_s"] for t in spin] == [t["wall_time_s"] for t in straight]
    assert all(t["also"] is None for t in spin + straight)
    twins = subprocess.run(
        [BIN / "trrg-trials", "--all", str(suite), "--backend", "mock", "--seeds", "1"]
        + ["--open-loop-only"],
        env=environment_with(site),
        capture_output=True,
        text=True,
        timeout=240,
    )
    assert twins.returncode == 0, twins.stdout + twins.stderr
    assert "## spin: open.yaml" in twins.stdout and "closed.yaml" not in twins.stdout


def test_a_run_judged_by_two_scorers_gives_each_its_report():
    report = TrialsReport("t", "judge", "sim")
    both = TrialResult(0, "success", True, 1.0, "held", data={"a": 1})
    both.also = {"strict": {"success": False, "time_to_success_s": None, "detail": "crooked"}}
    broke = TrialResult(1, "crash", False, None, "trial broke: segfault", error="segfault")
    report.results = [both, broke]
    strict = judged_by(report, "strict")
    assert strict.scorer == "strict"
    first, second = strict.results
    assert (first.success, first.detail, first.data, first.also) == (False, "crooked", None, None)
    assert second.error == "segfault" and second.detail == "trial broke: segfault"
    own = judged_by(report, "judge").results[0]
    assert (own.success, own.detail, own.also) == (True, "held", None)
    report.results = [TrialResult(2, "success", True, 1.0, "held")]
    with pytest.raises(ValueError, match="seed 2's run was not judged by scorer 'strict'"):
        judged_by(report, "strict")


def result(seed: int, success: bool, detail: str) -> TrialResult:
    return TrialResult(seed, "success", success, 1.0 if success else None, detail)


def test_failures_are_counted_by_kind_with_their_numbers_left_out():
    report = TrialsReport("t", "judge", "sim")
    report.results = [
        result(0, False, "dropped after 1.2 turns: the pen rests on the table"),
        result(1, False, "dropped after 3.0 turns: roller A lost it"),
        result(2, False, "2 cards off the deck, 1 held"),
        result(3, True, "held"),
    ]
    assert failure_kinds(report) == "dropped after N turns (2), N cards off the deck (1)"
    report.results = [result(0, True, "held")]
    assert failure_kinds(report) == "none"


def test_a_claim_is_judged_over_all_the_scenes_of_its_tree_and_unmeasured_if_not_run():
    suite = Suite(
        tasks=(SuiteTask("planar", "closed.yaml", ("open.yaml",), ("a", "b")),),
        claims=(
            SuiteClaim("keeps spinning", "planar", rate_at_least=0.75),
            SuiteClaim("drops blind", "planar", tree="open.yaml", failures_say="dropped"),
        ),
    )
    a, b = TrialsReport("closed", "s", "sim"), TrialsReport("closed", "s", "sim")
    a.results = [result(0, True, "ok"), result(1, True, "ok")]
    b.results = [result(0, True, "ok"), result(1, False, "dropped")]
    done = [
        (Row("planar", "closed.yaml", "a", True), a),
        (Row("planar", "closed.yaml", "b", True), b),
    ]
    spinning, blind = judge_claims(suite, done)
    assert spinning.reproduced is True and spinning.measured.startswith("3/4 = 75 %")
    assert blind.reproduced is None and blind.measured == "not run"


def test_a_task_named_twice_is_refused():
    with pytest.raises(ValueError, match="task 'card' is named twice"):
        Suite(tasks=(SuiteTask("card", "card.yaml"), SuiteTask("card", "other.yaml")))


def test_a_claim_about_a_tree_the_task_does_not_have_is_refused():
    with pytest.raises(ValueError, match="not one of task 'card'"):
        Suite(
            tasks=(SuiteTask("card", "card.yaml"),),
            claims=(SuiteClaim("x", "card", tree="pen.yaml"),),
        )


def test_a_mistake_in_the_suite_file_is_reported_where_it_is(tmp_path, capsys):
    suite = tmp_path / "suite.yaml"
    suite.write_text(SUITE.replace("    open_loop:", "    opn_loop:"))
    with pytest.raises(TreeErrors) as raised:
        load_suite(suite)
    message = str(raised.value)
    assert f"{suite}:7:5: [tasks[0].opn_loop] unknown setting 'opn_loop'" in message
    assert "(did you mean 'open_loop'" in message
    suite.write_text(SUITE.replace("rate_at_least: 0.6", "rate_at_least: 6"))
    assert trials_main(["--all", str(suite), "--seeds", "1", "--backend", "mock"]) == 2
    err = capsys.readouterr().err
    assert f"{suite}:11:20: [claims[0].rate_at_least]" in err
    assert "Traceback" not in err


@pytest.mark.parametrize(
    "args, message",
    [
        (
            ["trees/card_pick.yaml", "--all"],
            "--all runs the suite's trees on their own scenes: drop a tree file",
        ),
        (["--all", "--scene", "pen"], "drop --scene"),
        (["--all", "no_such_suite.yaml"], "--all: suite file 'no_such_suite.yaml' not found"),
        (["--markdown", "x.md", "trees/card_pick.yaml"], "--markdown is for the suite of --all"),
        (["trees/card_pick.yaml", "--tasks", "pen_rotate"], "--tasks is for the suite of --all"),
        (["--all", "--tasks", "pen_rotat"], "no task 'pen_rotat' in the suite (did you mean"),
        (
            ["--all", "--scenes", "planar_elipse"],
            "--scenes: no task of the suite lists scene 'planar_elipse' (did you mean",
        ),
        (["--all", "--scenes", "pen", "--from-json", "a.json"], "--scenes picks rows to run"),
        (["trees/card_pick.yaml", "--scenes", "pen"], "--scenes is for the suite of --all"),
        (
            ["--all", "--closed-loop-only", "--from-json", "a.json"],
            "--closed-loop-only picks rows to run; --from-json runs nothing",
        ),
        (
            ["--all", "--closed-loop-only", "--open-loop-only"],
            "--closed-loop-only and --open-loop-only leave nothing to run",
        ),
        (["trees/card_pick.yaml", "--open-loop-only"], "--open-loop-only is for the suite"),
        ([], "give a tree file, or --all for the suite's trees"),
        (["--all", "--from-json", "missing.json"], "--from-json: cannot read 'missing.json'"),
        (
            ["trees/card_pick.yaml", "--from-json", "a.json"],
            "--from-json is for the suite of --all",
        ),
    ],
)
def test_bad_suite_flags_exit_2_without_traceback(capsys, monkeypatch, args, message):
    monkeypatch.chdir(ROOT)
    assert trials_main([*args, "--seeds", "1"]) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err


def test_part_of_the_suite_may_be_run_alone():
    suite = load_suite(ROOT / "docs" / "results.yaml")
    every = suite_rows(suite)
    assert RowChoice().rows(suite) == every
    pen = RowChoice(("pen_rotate", "planar_reorient"), closed_loop_only=True).rows(suite)
    assert [(r.task, r.tree, r.scene) for r in pen] == [
        ("pen_rotate", "pen_rotate.yaml", None),
        ("planar_reorient", "planar_reorient.yaml", "planar_ellipse"),
        ("planar_reorient", "planar_reorient.yaml", "planar_irregular_a"),
        ("planar_reorient", "planar_reorient.yaml", "planar_irregular_b"),
    ]
    twins = [r for r in RowChoice(("cable_trace",)).rows(suite) if not r.closed_loop]
    assert [r.tree for r in twins] == [
        "cable_trace_shear_open_loop.yaml",
        "cable_trace_open_loop.yaml",
    ]
    assert RowChoice(("cable_trace",), open_loop_only=True).rows(suite) == twins
    ellipse = RowChoice(scenes=("planar_ellipse",)).rows(suite)
    assert [(r.task, r.tree, r.scene) for r in ellipse] == [
        ("planar_reorient", "planar_reorient.yaml", "planar_ellipse"),
        ("planar_reorient", "planar_reorient_open_loop.yaml", "planar_ellipse"),
    ]
    assert RowChoice(("pen_rotate",), scenes=("planar_ellipse",)).rows(suite) == []
    pen = RowChoice(("pen_axis", "pen_rotate"), closed_loop_only=True).rows(suite)
    assert [[(r.task, r.scorer) for r in group] for group in shared_runs(pen)] == [
        [("pen_rotate", None), ("pen_axis", "pen_axis")]
    ]


def test_the_shipped_suite_names_trees_that_exist():
    suite = load_suite(ROOT / "docs" / "results.yaml")
    folder = ROOT / "docs" / suite.trees_folder
    for task in suite.tasks:
        for tree in task.trees():
            assert (folder / tree).is_file(), tree
    assert suite.claims

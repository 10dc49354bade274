"""trrg-trials: the Wilson interval, bad input, the tree's `scorer:` key, and scorers that
judge runs from ground truth rather than from the tree's own outcome."""

from __future__ import annotations

import dataclasses
import json
import re
import shlex
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path
from types import SimpleNamespace

import pytest

from trrg_bt.drivers.sim.scorers.card import (
    CARD_HELD_LIFT_M,
    CARD_MAX_SLIP_M_S,
    CARD_MIN_ROLLER_FORCE_N,
    CardPickScorer,
    CardState,
    card_pick_scorer,
    judge_cards,
)
from trrg_bt.errors import UsageError
from trrg_bt.hal.arm import Pose
from trrg_bt.hooks.manager import load_plugins
from trrg_bt.hooks.specs import hookimpl
from trrg_bt.runtime.launch import LaunchOptions, launch, load_tree
from trrg_bt.runtime.scoring import SampledScorer
from trrg_bt.tools.trials import format_summary, run_trials, trials_main, wilson_interval
from trrg_bt.tools.trials.results import TrialsSummary

ROOT = Path(__file__).parents[1]
CARD_PICK = str(ROOT / "trees" / "card_pick.yaml")
BIN = Path(sys.executable).parent


# --- the Wilson score interval ---------------------------------------------------------
@pytest.mark.parametrize(
    ("successes", "n", "low", "high"),
    [
        (0, 20, 0.0, 0.1611),
        (18, 20, 0.6990, 0.9721),
        (20, 20, 0.8389, 1.0),
        (5, 10, 0.2366, 0.7634),
        (1, 1, 0.2065, 1.0),
    ],
)
def test_wilson_interval_known_values(successes, n, low, high):
    got_low, got_high = wilson_interval(successes, n)
    assert got_low == pytest.approx(low, abs=5e-5)
    assert got_high == pytest.approx(high, abs=5e-5)


def test_wilson_interval_is_symmetric_and_refuses_no_trials():
    low, high = wilson_interval(3, 17)
    assert wilson_interval(14, 17) == pytest.approx((1 - high, 1 - low))
    assert wilson_interval(3, 17, z=2.576)[0] < low  # 99 % is wider
    with pytest.raises(ValueError, match="at least one trial"):
        wilson_interval(0, 0)
    with pytest.raises(ValueError, match="between 0 and n"):
        wilson_interval(5, 4)


# --- bad input exits 2 -----------------------------------------------------------------
def write_tree(tmp_path: Path, top: str = "", body: str = "{wait: {duration_s: 0.2}}") -> Path:
    tree = tmp_path / "t.yaml"
    tree.write_text(f"version: 1\nmain: t\nscene: card_deck\n{top}trees:\n  t: {body}\n")
    return tree


@pytest.mark.parametrize(
    ("args", "message"),
    [
        ([CARD_PICK, "--seeds", "0"], "argument --seeds: expected 1 or more seeds, got 0"),
        ([CARD_PICK, "--seeds", "x"], "argument --seeds: expected a whole number, got 'x'"),
        ([CARD_PICK, "--seeds", "2", "--workers", "0"], "expected 1 or more workers, got 0"),
        ([CARD_PICK], "error: --seeds N is required: the number of seeds to run"),
        (["missing.yaml", "--seeds", "2"], "error: tree file 'missing.yaml' not found"),
        (
            [CARD_PICK, "--seeds", "1", "--scorer", "card_pik"],
            "error: unknown scorer 'card_pik' (did you mean 'card_pick'?); installed: ",
        ),
        (
            [CARD_PICK, "--seeds", "1", "--backend", "mock"],
            "scorer 'card_pick' reads the simulator's ground truth (card bodies and their"
            " contacts); backend 'mock' is not the simulator: use --backend sim",
        ),
        (
            [CARD_PICK, "--seeds", "1", "--backend", "sm"],
            "unknown backend 'sm' (did you mean 'sim'?)",
        ),
        ([CARD_PICK, "--seeds", "1", "--json", "/no/such/dir/r.json"], "'/no/such/dir' does not"),
        (
            [CARD_PICK, "--seeds", "1", "--scene", "card_dek"],
            "unknown scene 'card_dek' (did you mean 'card_deck'?)",
        ),
        (
            [CARD_PICK, "--seeds", "1", "--scene", "pen"],
            "scorer 'card_pick' needs a scene with a card deck (card_deck); scene 'pen'",
        ),
    ],
)
def test_bad_input_exits_2_without_traceback(capsys, args, message):
    assert trials_main(args) == 2
    captured = capsys.readouterr()
    assert message in captured.err
    assert "Traceback" not in captured.err
    assert "seed" not in captured.out  # nothing ran


def test_a_tree_without_a_scorer_needs_one_named(capsys, tmp_path):
    tree = write_tree(tmp_path)
    assert trials_main([str(tree), "--seeds", "1"]) == 2
    err = capsys.readouterr().err
    assert f"error: {tree} names no scorer: add a top-level 'scorer:' key or give --scorer" in err
    assert re.search(r"\(installed: .*\bcard_pick\b.*\)", err)


def test_a_scene_without_cards_cannot_be_scored_as_a_card_pick(capsys, tmp_path):
    tree = write_tree(tmp_path, top="scorer: card_pick\n")
    tree.write_text(tree.read_text().replace("scene: card_deck", "scene: empty"))
    assert trials_main([str(tree), "--seeds", "1"]) == 2
    assert "scene 'empty' has no cards" in capsys.readouterr().err


def test_a_backend_without_ground_truth_cannot_be_scored():
    hardware = SimpleNamespace(name="ur5e_trrg")  # no ground_truth(): a real hand
    with pytest.raises(UsageError, match="backend 'ur5e_trrg' has none"):
        card_pick_scorer(None, hardware)


# --- the tree file's scorer: key ---------------------------------------------------------
def test_the_tree_names_its_scorer():
    plugins = load_plugins()
    tree = load_tree(Path(CARD_PICK), plugins)
    assert tree.scorer == "card_pick"
    assert tree.scorer_loc is not None and tree.scorer_loc.col == 9
    assert "card_pick" in plugins.scorers
    assert plugins.scorers.entry("card_pick").plugin == "sim_backend"


def test_an_unknown_scorer_in_the_tree_is_reported_where_it_is_written(capsys, tmp_path):
    tree = write_tree(tmp_path, top="scorer: card_pik\n")
    assert trials_main([str(tree), "--seeds", "1"]) == 2
    err = capsys.readouterr().err
    assert f"{tree}:4:9: unknown scorer 'card_pik' (did you mean 'card_pick'?); installed: " in err
    assert "1 error; nothing was run" in err


def test_a_misspelt_scorer_key_and_a_non_string_scorer_are_tree_errors(capsys, tmp_path):
    tree = write_tree(tmp_path, top="scorr: card_pick\n")
    assert trials_main([str(tree), "--seeds", "1"]) == 2
    assert f"{tree}:4:1: unknown top-level key 'scorr' (did you mean 'scorer'?)" in (
        capsys.readouterr().err
    )
    tree = write_tree(tmp_path, top="scorer: [card_pick]\n")
    assert trials_main([str(tree), "--seeds", "1"]) == 2
    assert f"{tree}:4:9: 'scorer' must be a string" in capsys.readouterr().err


def test_the_schema_knows_the_scorer_key():
    from trrg_bt.runtime.launch import catalogue
    from trrg_bt.tree.schema import tree_schema

    properties = tree_schema(catalogue(load_plugins()))["properties"]
    assert properties["scorer"]["type"] == "string"


# --- the card_pick scorer's idea of "held" ------------------------------------------------
def card(name="card_0", rise_m=0.02, forces=(1.0, 1.0), supports=(), slip_m_s=0.0):
    return CardState(name, rise_m, {"A": forces[0], "B": forces[1]}, tuple(supports), slip_m_s)


def resting(name):
    return card(name, rise_m=-0.0005, forces=(0.0, 0.0), slip_m_s=0.05)


@pytest.mark.parametrize(
    ("cards", "held", "detail"),
    [
        ([card("card_1"), resting("card_0")], "card_1", "card_1 held"),
        ([resting("card_0"), resting("card_1")], None, "no card off the deck"),
        (
            [card("card_0"), card("card_1", rise_m=0.012, forces=(0.5, 0.0))],
            None,
            "2 cards off the deck: card_0, card_1",
        ),
        (
            [card("card_0", forces=(1.0, CARD_MIN_ROLLER_FORCE_N / 2))],
            None,
            "card_0 off the deck but not held: not pinched by roller B",
        ),
        (
            [card("card_0", rise_m=CARD_HELD_LIFT_M * 0.7)],
            None,
            "card_0 off the deck but not held: only 7 mm up",
        ),
        (
            [card("card_0", slip_m_s=CARD_MAX_SLIP_M_S * 4)],
            None,
            "card_0 off the deck but not held: slipping in the hand at 80 mm/s",
        ),
        (
            [card("card_0", supports=("deck_base",))],
            None,
            "card_0 off the deck but not held: resting on deck_base",
        ),
        (
            [card("card_0"), card("card_1", rise_m=-0.05, forces=(0.0, 0.0))],
            None,
            "1 card fell off the stand: card_1",
        ),
    ],
    ids=["one", "none", "two", "loose", "low", "slipping", "propped", "dropped"],
)
def test_which_card_is_held(cards, held, detail):
    assert judge_cards(cards) == (held, detail)


@dataclass
class Contact:
    geom1: str
    geom2: str
    normal_force_n: float


@dataclass
class Truth:
    """The parts of SimGroundTruth the card scorer reads."""

    time_s: float
    objects: dict
    contacts: list
    tcp_pose: Pose

    def contacts_between(self, a, b):
        return [c for c in self.contacts if {c.geom1, c.geom2} == {a, b}]


def deck_truth(time_s, tcp_z, card_1_z, pinched=True):
    body = lambda z: SimpleNamespace(position_m=(0.5, 0.0, z))  # noqa: E731
    contacts = [Contact("A_roller", "card_1", 1.3), Contact("card_1", "B_roller", 1.3)]
    return Truth(
        time_s,
        {"card_0": body(0.0610), "card_1": body(card_1_z)},
        contacts if pinched else contacts[:1],
        Pose((0.3, 0.0, tcp_z), (0.0, 0.0, 0.0)),
    )


def score(truths):
    scorer = CardPickScorer(["card_0", "card_1"])
    for truth in truths:
        scorer.sample(SimpleNamespace(backend=SimpleNamespace(ground_truth=lambda t=truth: t)))
    return scorer.verdict()


def test_time_to_success_is_when_the_card_stayed_held_to_the_end():
    lifted = [deck_truth(0.0, 0.0610, 0.0610)]
    lifted += [deck_truth(0.1 * i, 0.0610 + 0.004 * i, 0.0610 + 0.004 * i) for i in (1, 2, 3)]
    verdict = score(lifted)
    assert verdict.success and verdict.detail == "card_1 held"
    assert verdict.time_to_success_s == pytest.approx(0.3)  # 12 mm up: clear of the deck

    slipped = lifted + [deck_truth(0.4, 0.082, 0.0740)]  # the hand rose 9 mm, the card 1 mm
    slipped += [deck_truth(0.5, 0.086, 0.0780), deck_truth(0.6, 0.090, 0.0820)]
    verdict = score(slipped)
    assert verdict.success and verdict.time_to_success_s == pytest.approx(0.5)

    dropped = lifted + [deck_truth(0.4, 0.078, 0.0780, pinched=False)]
    verdict = score(dropped)
    assert not verdict.success and verdict.time_to_success_s is None
    assert verdict.detail == "card_1 off the deck but not held: not pinched by roller B"


# --- scorers on real runs ---------------------------------------------------------------
class CountingScorer(SampledScorer):
    def __init__(self):
        super().__init__(every_ticks=5)
        self.ticks: list[int] = []
        self.after_the_run: list[int] = []  # samples on_end had to catch up on

    def sample(self, run):
        self.ticks.append(run.tick)
        if self.result is not None:
            self.after_the_run.append(run.tick)


def test_sampled_scorers_see_the_start_every_nth_tick_and_the_last_tick(tmp_path):
    tree = write_tree(tmp_path, body="{wait: {duration_s: 0.125}}")
    counting = CountingScorer()
    result = launch(LaunchOptions(tree=tree, backend="mock"), [counting])
    assert result.outcome == "success" and result.ticks == 14
    assert counting.ticks == [0, 5, 10, 14]
    assert counting.after_the_run == []  # the last tick was seen while the world was live


def test_the_scorer_overrules_a_tree_that_succeeds_without_a_card(tmp_path):
    """A tree that only waits returns SUCCESS; the card_pick scorer sees no card taken."""
    tree = write_tree(tmp_path, top="scorer: card_pick\n")
    shown = []
    report = run_trials(tree, [0, 1], workers=1, on_result=shown.append)
    assert [r.seed for r in shown] == [0, 1]
    assert [r.outcome for r in report.results] == ["success", "success"]
    assert [r.success for r in report.results] == [False, False]
    assert {r.detail for r in report.results} == {"no card off the deck"}
    summary = report.summary()
    assert (summary.successes, summary.tree_successes) == (0, 2)
    assert summary.overruled_seeds == (0, 1)
    assert summary.time_to_success_median_s is None
    assert summary.interval_95 == pytest.approx(wilson_interval(0, 2))
    assert report.backend == "sim" and report.scorer == "card_pick"


class Broken(SampledScorer):
    def sample(self, run):
        if run.tick >= 3:
            raise RuntimeError("lost the world")


def scorer_plugin(**factories):
    plugin = SimpleNamespace(__name__="test_scorers")
    plugin.trrg_register_scorers = hookimpl(
        lambda scorers: [scorers.add(name, f) for name, f in factories.items()]
    )
    return load_plugins(extra=[plugin])


def test_a_scorer_that_breaks_is_a_broken_trial_not_a_verdict(tmp_path):
    tree = write_tree(tmp_path, top="scorer: broken\n")
    plugins = scorer_plugin(broken=lambda tree, backend: Broken(every_ticks=1))
    report = run_trials(tree, [0], backend="mock", plugins=plugins)
    (result,) = report.results
    assert result.outcome == "error" and not result.success
    assert result.error == "scorer raised RuntimeError: lost the world"
    assert report.summary().errors == 1
    assert "trial(s) broke" in format_summary(report.summary())[-1]


def test_a_factory_refusing_the_backend_stops_the_trials_before_any_run(tmp_path):
    def no_truth(tree, backend):
        raise UsageError(f"backend '{backend.name}' has no ground truth")

    tree = write_tree(tmp_path, top="scorer: picky\n")
    started = []
    with pytest.raises(UsageError, match="backend 'mock' has no ground truth"):
        run_trials(
            tree,
            [0, 1],
            backend="mock",
            plugins=scorer_plugin(picky=no_truth),
            on_start=started.append,
        )
    assert started == []


def test_json_results_and_summary_lines(capsys, tmp_path):
    top = "scorer: card_pick\nblackboard: {wait_s: 0.1}\n"
    tree = write_tree(tmp_path, top=top, body='{wait: {duration_s: "{wait_s}"}}')
    out_file = tmp_path / "r.json"
    args = [str(tree), "--seeds", "1", "--first-seed", "7", "--json", str(out_file)]
    args += ["--set", "wait_s=0.2"]
    assert trials_main(args) == 0
    out = capsys.readouterr().out
    assert re.search(
        r"^\s+7\s+success\s+failure\s+0\.20\s+\d+\.\d\s+no card off the deck$", out, re.M
    )
    assert "success rate: 0/1 = 0% (95% Wilson interval 0% to 79%)" in out
    assert "time to success: no successes" in out
    assert "the scorer overruled it for seed 7" in out
    data = json.loads(out_file.read_text())
    assert data["summary"]["trials"] == 1 and data["summary"]["successes"] == 0
    assert data["trials"][0]["seed"] == 7 and data["trials"][0]["outcome"] == "success"
    assert data["trials"][0]["success"] is False
    assert data["command"] == "trrg-trials " + shlex.join(args)  # with its --set, to run again
    assert "CPUs, Python" in data["made"]


# --- the real task, in parallel -------------------------------------------------------------
SEED_LINE = re.compile(
    r"^\s+(?P<seed>\d+)\s+(?P<tree>success|failure|timeout|aborted|fault|error|crash)"
    r"\s+(?P<verdict>success|failure)\s+(?P<sim>\d+\.\d\d)\s+(?P<wall>\d+\.\d)\s+(?P<detail>\S.*)$",
    re.M,
)


@pytest.mark.slow
def test_card_pick_trials_in_two_worker_processes(tmp_path):
    out_file = tmp_path / "trials.json"
    done = subprocess.run(
        [BIN / "trrg-trials", CARD_PICK, "--seeds", "2", "--workers", "2", "--json", out_file],
        capture_output=True,
        text=True,
        timeout=600,
        cwd=ROOT,
    )
    assert done.returncode == 0, done.stderr
    out = done.stdout
    assert (
        f"trrg-trials {CARD_PICK}: seeds 0..1 on backend 'sim', scorer 'card_pick', 2 workers"
        in out
    )
    lines = list(SEED_LINE.finditer(out))
    assert [int(m["seed"]) for m in lines] == [0, 1]
    successes = sum(m["verdict"] == "success" for m in lines)
    for m in lines:
        assert 2.0 < float(m["sim"]) < 20.0
        if m["verdict"] == "success":
            assert re.fullmatch(r"card_\d held from \d+\.\d\d s", m["detail"]), m["detail"]
    rate = re.search(
        r"^success rate: (\d)/2 = (\d+)% \(95% Wilson interval (\d+)% to (\d+)%\)$", out, re.M
    )
    assert rate and int(rate[1]) == successes
    low, high = wilson_interval(successes, 2)
    assert (int(rate[3]), int(rate[4])) == (round(low * 100), round(high * 100))
    if successes:
        assert re.search(
            r"^time to success: median \d+\.\d\d s, range \d+\.\d\d to \d+\.\d\d s", out, re.M
        )
    else:
        assert "time to success: no successes" in out
    data = json.loads(out_file.read_text())
    assert [t["seed"] for t in data["trials"]] == [0, 1]
    assert data["summary"]["successes"] == successes
    assert "Traceback" not in done.stderr


def test_successes_a_scorer_does_not_time_are_not_called_none():
    """A scan is judged once it is finished: its scorer times no success."""
    untimed = TrialsSummary(
        trials=3,
        successes=2,
        rate=2 / 3,
        interval_95=wilson_interval(2, 3),
        time_to_success_median_s=None,
        time_to_success_min_s=None,
        time_to_success_max_s=None,
        tree_successes=3,
        overruled_seeds=(1,),
        errors=0,
    )
    lines = format_summary(untimed)
    assert lines[1] == "time to success: not timed (2 successes; the scorer gives no time)"
    none = dataclasses.replace(untimed, successes=0, rate=0.0, interval_95=wilson_interval(0, 3))
    assert format_summary(none)[1] == "time to success: no successes"

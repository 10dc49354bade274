"""Every tree shipped in trees/ runs: to success on the mock where the mock has its scene,
and every task tree on the simulator, judged by its scorer from ground truth."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from trrg_bt.hooks.manager import load_plugins
from trrg_bt.runtime.launch import LaunchOptions, launch, load_tree, make_backend, make_sensors
from trrg_bt.runtime.runner import RunConfig, run_tree
from trrg_bt.tools.trials import run_trials

TREES = Path(__file__).parents[1] / "trees"
RUNNABLE = sorted(p for p in TREES.rglob("*.yaml") if "lib" not in p.relative_to(TREES).parts)
PLUGINS = load_plugins()


def where_it_runs(path: Path) -> tuple[bool, bool]:
    """(runs on the mock, is a task for the simulator), read from the file's `scene` and
    `scorer` keys alone, so that collecting never loads a tree: each test loads its own, and
    a broken tree fails that test under its name. A file whose keys cannot be read counts as
    both, so that its tests load it and say why."""
    try:
        keys = yaml.safe_load(path.read_text(encoding="utf-8"))
        scene, scorer = keys.get("scene"), keys.get("scorer")
        on_the_mock = scene is None or "mock" in PLUGINS.scenes[scene].builders
    except (OSError, yaml.YAMLError, AttributeError, KeyError, TypeError):
        return True, True
    return on_the_mock, scorer is not None


WHERE = {p: where_it_runs(p) for p in RUNNABLE}
ON_THE_MOCK = [p for p in RUNNABLE if WHERE[p][0]]
TASKS = [p for p in RUNNABLE if WHERE[p][1]]
# Trees run on the simulator by a test of their own, which checks more of what they do:
# not run again here, to keep the suite within its time.
OWN_TESTS = {
    "actuation_modes": "test_actuation_modes.py (each mode, judged from ground truth)",
    "roll_vs_regrasp": "test_experiment_roll_vs_regrasp.py (a condition through trrg-experiment)",
    "scan_cup.yaml": "test_scan_cup.py (its passes scripted, the cloud against the true surface)",
}
SIM_TASKS = [p for p in TASKS if p.relative_to(TREES).parts[0] not in OWN_TESTS]
OPEN_LOOP_RUN_S = 3.0  # of run time: the twin builds, grasps and rolls on the simulator


def tree_id(path: Path) -> str:
    return str(path.relative_to(TREES))


def test_every_tree_runs_somewhere():
    assert set(ON_THE_MOCK) | set(TASKS) == set(RUNNABLE)


@pytest.mark.parametrize("path", ON_THE_MOCK, ids=tree_id)
def test_tree_runs_to_success(path):
    result = launch(LaunchOptions(tree=path, backend="mock", timeout_s=30.0))
    assert result.outcome == "success", f"{result.failing_path}: {result.message}"


@pytest.mark.slow
@pytest.mark.parametrize("path", SIM_TASKS, ids=tree_id)
def test_task_tree_runs_on_the_simulator_and_closed_loop_ones_succeed(
    path, sim_calibrated, tmp_path, monkeypatch
):
    """Seed 1 of each task on the simulator, judged by the tree's scorer; an open-loop
    twin need only run, for its first `OPEN_LOOP_RUN_S` (docs/results.md has their rates,
    from whole runs). Run from a folder of its own: what a tree writes (a scan's files)
    goes there."""
    monkeypatch.chdir(tmp_path)
    if path.stem.endswith("open_loop"):
        (trial,) = run_trials(path, [1], plugins=PLUGINS, timeout_s=OPEN_LOOP_RUN_S).results
        assert trial.error is None, trial.error
        assert trial.outcome in ("success", "failure", "timeout"), trial.message
        return
    (trial,) = run_trials(path, [1], plugins=PLUGINS).results
    assert trial.error is None, trial.error
    assert trial.outcome in ("success", "failure"), trial.message
    assert trial.success, trial.detail


def run_card_pick(seed: int, sets: dict | None = None):
    """card_pick.yaml on the mock with `seed`; the run's result and the deck's ground truth."""
    plugins = load_plugins()
    tree = load_tree(TREES / "card_pick.yaml", plugins, sets)
    backend = make_backend(plugins, "mock", tree.scene, seed, 100.0)
    result = run_tree(tree, backend, make_sensors(plugins, backend), RunConfig(timeout_s=30.0))
    return result, backend.ground_truth().deck


def picked_exactly_one_card(deck) -> bool:
    """The scorer: the top card alone in the hand, nothing else lifted or dropped."""
    top = deck.n_cards - 1
    return (
        deck.cards_held == 1
        and deck.held_cards == (top,)
        and deck.cards_dropped == 0
        and deck.cards_on_deck == deck.n_cards - 1
    )


@pytest.mark.parametrize("seed", range(5))
def test_card_pick_ends_holding_exactly_one_card(seed):
    """Judged from the mock's ground truth, not from the tree's own opinion."""
    result, deck = run_card_pick(seed)
    assert result.outcome == "success", f"{result.failing_path}: {result.message}"
    assert picked_exactly_one_card(deck), deck
    assert deck.phase == "held" and deck.separated_at_s is not None
    assert sum(deck.peeled_groups) == deck.n_cards - 1  # the rest were pushed back in


@pytest.mark.parametrize(
    "sets",
    [
        {"peel_speed_rad_s": 1.5},  # the wrong way: A drags the bottom cards out
        {"settle_s": 0.0, "step_ratio": 1.05, "step_hold_s": 0.0},  # the onset taken for the event
        {"reach_offset_m": [0.025, 0.0, 0.0]},  # closes in front of the edge
    ],
    ids=["wrong_way", "onset_as_event", "short_reach"],
)
@pytest.mark.parametrize("seed", range(3))
def test_card_pick_variants_that_do_not_pick_one_card(seed, sets):
    _, deck = run_card_pick(seed, sets)
    assert not picked_exactly_one_card(deck), deck

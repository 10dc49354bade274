"""trrg-experiment and its roll-vs-regrasp experiment: the registry, the command's
errors, the table and the JSON from recorded runs, and one short run on the simulator."""

from __future__ import annotations

import json
import math
import types

import pytest

from trrg_bt.hooks.manager import load_plugins
from trrg_bt.hooks.registries import DuplicateNameError, ExperimentRegistry
from trrg_bt.hooks.specs import hookimpl
from trrg_bt.tools.experiments import experiment_main
from trrg_bt.tools.experiments.command import run_command
from trrg_bt.tools.experiments.roll_vs_regrasp import (
    CONDITIONS,
    TREES_DIR,
    ConditionRuns,
    chosen_conditions,
    runs_json,
    spread_text,
    table_markdown,
    write_plot,
)
from trrg_bt.tools.trials import TrialResult, run_trials


def recorded(seed: int, revolutions: float, lost_s: float | None) -> TrialResult:
    """A run as the prism_turn scorer leaves it."""
    data = {
        "time_s": [0.0, 0.02, 0.04],
        "v_s_mm": [math.nan, 1.5, -0.5],
        "turn_rad": [0.0, 0.1, 0.2],
        "off_centre_mm": [math.nan, 2.0, 30.0],
        "revolutions": revolutions,
        "lost_s": lost_s,
        "lost_reason": "tipped over" if lost_s is not None else "",
    }
    return TrialResult(seed, "success", lost_s is None, None, "detail", data=data)


def by_name(name: str):
    return next(c for c in CONDITIONS if c.name == name)


def test_the_built_in_experiment_is_registered_and_listed(capsys):
    plugins = load_plugins()
    assert "roll-vs-regrasp" in plugins.experiments
    assert plugins.experiments.entry("roll-vs-regrasp").plugin == "experiments"
    assert experiment_main(["--list"]) == 0
    assert "roll-vs-regrasp" in capsys.readouterr().out


def test_a_lab_adds_its_own_experiment_through_the_hook(capsys):
    ran = []

    class Bounce:
        doc = "a lab's own"

        def add_arguments(self, parser):
            parser.add_argument("--height-m", type=float, default=0.1)

        def run(self, args, plugins):
            ran.append(args.height_m)
            return 0

    lab = types.SimpleNamespace(
        __name__="lab_experiments",
        trrg_register_experiments=hookimpl(lambda experiments: experiments.add("bounce", Bounce())),
    )
    plugins = load_plugins(extra=[lab])
    assert run_command(["--list"], plugins) == 0
    listed = capsys.readouterr().out
    assert "bounce" in listed and "lab_experiments" in listed and "roll-vs-regrasp" in listed
    assert run_command(["bounce", "--height-m", "0.25"], plugins) == 0
    assert ran == [0.25]


def test_experiment_names_are_command_words_and_unique():
    registry = ExperimentRegistry()
    registry.add("roll-vs-regrasp", object())
    with pytest.raises(ValueError, match="hyphens"):
        registry.add("Roll_vs_Regrasp", object())
    with pytest.raises(DuplicateNameError):
        registry.add("roll-vs-regrasp", object())


@pytest.mark.parametrize(
    "argv, message",
    [
        (["roll-vs-regras"], "did you mean 'roll-vs-regrasp'"),
        (["--bogus"], "give an experiment's name or --list"),
        (["roll-vs-regrasp", "--seeds", "0"], "--seeds must be 1 or more"),
        (["roll-vs-regrasp", "--workers", "0"], "--workers must be 1 or more"),
        (["roll-vs-regrasp", "--first-seed", "-1"], "--first-seed must be 0 or more"),
        (["roll-vs-regrasp", "--duration-s", "nan"], "--duration-s must be a positive number"),
        (["roll-vs-regrasp", "--conditions", "roll_open_lop"], "did you mean 'roll_open_loop'"),
        (["roll-vs-regrasp", "--trees", "/nonexistent/trees"], "is not a folder of trees"),
        (["roll-vs-regrasp", "--seeds", "many"], "invalid int value"),
    ],
)
def test_bad_input_exits_2_without_a_traceback(argv, message, capsys):
    assert experiment_main(argv) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err


def test_conditions_are_chosen_by_name_in_the_order_given():
    assert [c.name for c in chosen_conditions(None)] == [c.name for c in CONDITIONS]
    picked = chosen_conditions("roll_closed_loop, regrasp_open_loop,roll_closed_loop")
    assert [c.name for c in picked] == ["roll_closed_loop", "regrasp_open_loop"]


def test_spread_is_median_with_range_and_mean_with_sd():
    assert spread_text([0.1, 0.2, 0.6]) == ("0.20 (0.10-0.60)", "0.30 ± 0.26")
    assert spread_text([0.5]) == ("0.50 (0.50-0.50)", "0.50 ± 0.00")
    assert spread_text([]) == ("-", "-")


def test_table_counts_losses_and_endings_as_the_papers():
    regrasp = ConditionRuns(by_name("regrasp_open_loop"))
    regrasp.results = [recorded(0, 0.1, 0.03), recorded(1, 0.2, 5.0), recorded(2, 0.5, None)]
    rolling = ConditionRuns(by_name("roll_closed_loop"))
    broken = TrialResult(1, "crash", False, None, "trial broke", error="boom")
    rolling.results = [recorded(0, 1.0, None), broken]
    table = table_markdown([regrasp, rolling]).splitlines()
    assert table[2] == (
        "| Regrasp open-loop | lost within 0.25 revolutions | 3 | 2/3 | 0.20 (0.10-0.50)"
        " | 0.27 ± 0.21 | 30.0 (2.0-30.0) | 2/3 |"  # seed 0 lost before its 30 mm
    )
    assert table[3] == (
        "| Roll closed-loop | stable (never lost) | 1 (1 broke) | 0/1 | 1.00 (1.00-1.00)"
        " | 1.00 ± 0.00 | 30.0 (30.0-30.0) | 1/1 |"
    )


def test_a_condition_the_paper_did_not_run_is_judged_against_nothing():
    ablation = ConditionRuns(by_name("roll_centred_no_touch"), [recorded(0, 2.0, None)])
    assert ablation.as_paper_says() is None
    (row,) = table_markdown([ablation]).splitlines()[2:]
    assert row.startswith("| Roll, pinch centred, no touch | not run | 1 | 0/1 |")
    assert row.endswith("| 30.0 (30.0-30.0) | - |")


def test_runs_json_keeps_every_series_with_no_contact_as_null():
    runs = ConditionRuns(by_name("roll_open_loop"), [recorded(4, 0.3, 2.0)])
    data = json.loads(json.dumps(runs_json([runs], [4])))
    (trial,) = data["conditions"]["roll_open_loop"]["trials"]
    assert trial["seed"] == 4 and trial["v_s_mm"] == [None, 1.5, -0.5]
    assert trial["off_centre_mm"] == [None, 2.0, 30.0]
    assert trial["lost_s"] == 2.0 and trial["revolutions"] == 0.3


def test_the_plot_is_written_or_skipped_when_matplotlib_is_missing(tmp_path, monkeypatch):
    runs = [ConditionRuns(c, [recorded(0, 0.1, 0.03)]) for c in CONDITIONS]
    path = tmp_path / "plot.png"
    try:
        import matplotlib  # noqa: F401
    except ImportError:
        assert write_plot(runs, path) is False and not path.exists()
    else:
        assert write_plot(runs, path) is True
        assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        monkeypatch.setitem(__import__("sys").modules, "matplotlib", None)  # as if missing
        assert write_plot(runs, tmp_path / "none.png") is False


@pytest.mark.slow
def test_one_short_condition_on_the_simulator_writes_table_and_runs(
    tmp_path, sim_calibrated, capsys
):
    """Roll open-loop for 1 s on seed 3: the scorer's series reach the JSON and the table."""
    out = tmp_path / "out"
    argv = ["roll-vs-regrasp", "--seeds", "1", "--first-seed", "3", "--duration-s", "1.0"]
    argv += ["--conditions", "roll_open_loop", "--out", str(out)]
    assert experiment_main(argv) == 0
    data = json.loads((out / "roll_vs_regrasp.json").read_text())
    assert data["seeds"] == [3]
    (trial,) = data["conditions"]["roll_open_loop"]["trials"]
    assert trial["seed"] == 3 and trial["error"] is None
    times = trial["time_s"]
    assert len(times) == len(trial["v_s_mm"]) == len(trial["turn_rad"]) > 50
    assert times == sorted(times) and times[-1] > 1.2  # pivots, grip, then a second of rolling
    felt = [v for v in trial["v_s_mm"] if v is not None]
    assert felt and all(abs(v) < 20.0 for v in felt)  # the contact is felt once gripped
    assert abs(trial["turn_rad"][-1]) > 0.05  # the rollers turned it
    table = (out / "roll_vs_regrasp.md").read_text()
    assert "| Roll open-loop | lost after 2.5 revolutions | 1 |" in table


@pytest.mark.slow
def test_centring_the_pinch_keeps_a_rolled_prism_on_the_mid_plane(sim_calibrated):
    """Seed 1, 3 s of rolling: with each finger pressing the same force the corners push
    the prism along the grasp axis for good; centre_pinch's split brings it back."""
    plugins = load_plugins()

    def farthest_off_centre_mm(tree: str) -> float:
        (trial,) = run_trials(
            TREES_DIR / tree, [1], sets={"turn_duration_s": 3.0}, plugins=plugins
        ).results
        assert trial.error is None, trial.error
        return ConditionRuns(by_name("roll_open_loop"), [trial]).largest_off_centre_mm()[0]

    assert farthest_off_centre_mm("roll_open_loop.yaml") > 10.0
    assert farthest_off_centre_mm("roll_centred_no_touch.yaml") < 4.0

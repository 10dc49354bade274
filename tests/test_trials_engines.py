"""trrg-trials sweeps and engines: a grid over tree values with one table per setting, best
first; the same seeds give the same results on Ray as on the local pool."""

from __future__ import annotations

import json
import subprocess
import sys
import time
import uuid
from pathlib import Path

import pytest
from leftovers import marked_processes
from outside_plugin import environment_with, install_plugin

from trrg_bt.errors import UsageError
from trrg_bt.tools.trials.command import split_values, sweep_grid

BIN = Path(sys.executable).parent

# A scorer whose verdict follows the seed and the tree's wait: succeeds on seeds not 1 mod 3,
# time to success the run's ticks; seed 5 segfaults its worker.
JUDGE = """
import ctypes

from trrg_bt.hooks.specs import hookimpl
from trrg_bt.runtime.scoring import Scorer, Verdict


class Judge(Scorer):
    def __init__(self, seed):
        self.seed = seed
        self.ticks = 0

    def on_tick(self, run):
        self.ticks += 1
        if self.seed == 5 and self.ticks == 3:
            ctypes.string_at(0)

    def verdict(self):
        return Verdict(self.seed % 3 != 1, 0.01 * self.ticks, f"{self.ticks} ticks")


@hookimpl
def trrg_register_scorers(scorers):
    scorers.add("judge", lambda tree, backend: Judge(backend.options.seed))
"""
TREE = "version: 1\nmain: t\nscorer: judge\nblackboard: {d: 0.1}\ntrees:\n  t: {wait: {duration_s: '{d}'}}\n"


@pytest.fixture
def lab(tmp_path):
    site = install_plugin(tmp_path / "site", "judge", JUDGE)
    tree = tmp_path / "t.yaml"
    tree.write_text(TREE)
    return site, tree


def trials(
    site: Path, tree: Path, *args: str, timeout_s: float = 180, **environ: str
) -> subprocess.CompletedProcess:
    return subprocess.run(
        [BIN / "trrg-trials", str(tree), "--backend", "mock", *args],
        env=environment_with(site, **environ),
        capture_output=True,
        text=True,
        timeout=timeout_s,
    )


def test_values_split_at_top_level_commas_only():
    assert split_values("0.1,0.2") == ["0.1", "0.2"]
    assert split_values("[0, 1],[2, 3],'a,b'") == ["[0, 1]", "[2, 3]", "'a,b'"]


def test_a_grid_is_every_combination_first_key_slowest():
    grid = sweep_grid(["a=1,2", "b=x,y,z"])
    assert grid[:4] == [
        {"a": 1, "b": "x"},
        {"a": 1, "b": "y"},
        {"a": 1, "b": "z"},
        {"a": 2, "b": "x"},
    ]
    assert len(grid) == 6
    with pytest.raises(UsageError, match="names 'a' twice"):
        sweep_grid(["a=1", "a=2"])
    with pytest.raises(UsageError, match="expects key=v1,v2"):
        sweep_grid(["a="])


def test_a_sweep_prints_one_line_per_setting_best_first_and_every_run_in_json(lab, tmp_path):
    site, tree = lab
    out_file = tmp_path / "sweep.json"
    done = trials(
        site,
        tree,
        "--seeds",
        "3",
        "--sweep",
        "d=0.3,0.1,0.2",
        "--workers",
        "2",
        "--json",
        str(out_file),
    )
    assert done.returncode == 0, done.stdout + done.stderr
    table = done.stdout.splitlines()
    rows = [line for line in table if line.rstrip().endswith(("d=0.1", "d=0.2", "d=0.3"))]
    # the same rate (seeds 0 and 2 of 0..2) everywhere: the shortest time to success first
    assert [row.split()[-1] for row in rows] == ["d=0.1", "d=0.2", "d=0.3"]
    assert all(row.split()[0] == "2/3" for row in rows)
    assert "best: d=0.1, chosen on seeds 0..2: check it on others (--first-seed 3)" in done.stdout
    data = json.loads(out_file.read_text())
    assert [s["sets"] for s in data["settings"]] == [{"d": 0.3}, {"d": 0.1}, {"d": 0.2}]
    assert all(len(s["trials"]) == 3 for s in data["settings"])
    assert data["settings"][0]["trials"][0]["sim_time_s"] == pytest.approx(0.3, abs=0.011)


def test_a_sweep_value_the_tree_cannot_take_is_refused_before_any_run(lab):
    site, tree = lab
    done = trials(site, tree, "--seeds", "2", "--sweep", "d=0.1,soon")
    assert done.returncode == 2
    assert "'duration_s'" in done.stderr and "soon" in done.stderr
    assert "Traceback" not in done.stderr and "seed" not in done.stdout


def test_an_address_without_the_ray_engine_is_refused(lab):
    site, tree = lab
    done = trials(site, tree, "--seeds", "1", "--address", "127.0.0.1:6379")
    assert done.returncode == 2 and "give --engine ray too" in done.stderr


def test_ray_gives_each_seed_the_result_the_local_pool_gives(lab, tmp_path):
    """One Ray instance started for the command on this machine; seed 5 kills its worker."""
    pytest.importorskip("ray")
    site, tree = lab
    local, ray = tmp_path / "local.json", tmp_path / "ray.json"
    seeds = ("--seeds", "4", "--first-seed", "3")
    on_pool = trials(site, tree, *seeds, "--workers", "2", "--json", str(local))
    marker = uuid.uuid4().hex
    ray_args = ("--engine", "ray", "--json", str(ray))
    on_ray = trials(site, tree, *seeds, *ray_args, timeout_s=300, TRRG_RAY_TEST=marker)
    assert on_ray.returncode == on_pool.returncode == 3, on_ray.stdout + on_ray.stderr
    assert "a local Ray instance" in on_ray.stdout and "Traceback" not in on_ray.stderr

    def kept(path):
        return [
            (t["seed"], t["outcome"], t["success"], t["time_to_success_s"], t["sim_time_s"])
            for t in json.loads(path.read_text())["trials"]
        ]

    pool_runs, ray_runs = kept(local), kept(ray)
    assert [r[0] for r in ray_runs] == [3, 4, 5, 6]
    assert [r for r in ray_runs if r[0] != 5] == [r for r in pool_runs if r[0] != 5]
    assert ray_runs[2][1:3] == pool_runs[2][1:3] == ("crash", False)
    deadline = time.monotonic() + 10.0
    while marked_processes(marker) and time.monotonic() < deadline:
        time.sleep(0.2)
    assert not marked_processes(marker), "a Ray process outlived the command"


def test_the_recordings_of_failed_seeds_are_kept_and_only_those(lab, tmp_path):
    site, tree = lab
    folder = tmp_path / "failures"
    done = trials(site, tree, "--seeds", "4", "--workers", "2", "--record-failures", str(folder))
    assert done.returncode == 0, done.stdout + done.stderr
    assert sorted(p.name for p in folder.iterdir()) == ["seed_1.rrd"]  # 1 mod 3 fails
    assert f"recordings of the 1 failed run(s) in {folder}" in done.stdout
    from test_recorder import entity_data

    assert "/tree/t" in entity_data(folder / "seed_1.rrd")


def test_a_failures_folder_in_a_missing_directory_is_refused(lab, tmp_path):
    site, tree = lab
    done = trials(site, tree, "--seeds", "1", "--record-failures", str(tmp_path / "a" / "b"))
    assert done.returncode == 2 and "does not exist" in done.stderr

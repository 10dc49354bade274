"""trrg-trials under faults: a worker process that crashes (abort, segfault, killed, out of
memory) costs only its own seed, Ctrl-C stops every worker and prints the partial table,
and no process is left behind."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
import uuid
from pathlib import Path

import pytest
from leftovers import marked_processes
from outside_plugin import environment_with, install_plugin

BIN = Path(sys.executable).parent

# A scorer that breaks its worker process on the 3rd tick, a different way for each seed,
# and makes the seeds from $SLOW_FROM_SEED on take 20 ms of wall time per tick.
CRASHING_PLUGIN = '''
import ctypes
import os
import resource
import signal
import time

from trrg_bt.hooks.specs import hookimpl
from trrg_bt.runtime.scoring import Scorer, Verdict


def out_of_memory():
    """A 4 GiB allocation under a 2 GiB address-space limit: MemoryError, nothing touched."""
    soft, hard = resource.getrlimit(resource.RLIMIT_AS)
    resource.setrlimit(resource.RLIMIT_AS, (2 << 30, hard))
    try:
        bytearray(4 << 30)
    finally:
        resource.setrlimit(resource.RLIMIT_AS, (soft, hard))


CRASHES = {
    1: os.abort,
    2: lambda: ctypes.string_at(0),  # a segfault, as a driver's C code might
    3: lambda: os.kill(os.getpid(), signal.SIGKILL),  # as the kernel's OOM killer does
    4: out_of_memory,
}


class Crashing(Scorer):
    def __init__(self, seed):
        self.seed = seed
        self.slow = seed >= int(os.environ.get("SLOW_FROM_SEED", "1000000"))

    def on_tick(self, run):
        if run.tick == 3 and self.seed in CRASHES:
            CRASHES[self.seed]()
        if self.slow:
            time.sleep(0.02)

    def verdict(self):
        return Verdict(True, 0.0, "survived")


@hookimpl
def trrg_register_scorers(scorers):
    scorers.add("crashing", lambda tree, backend: Crashing(backend.options.seed))
'''


@pytest.fixture
def crashing_site(tmp_path) -> Path:
    """A site directory with the crashing scorer's plugin installed (dist-info and module)."""
    return install_plugin(tmp_path / "site", "crashing", CRASHING_PLUGIN)


def write_tree(tmp_path: Path, duration_s: float) -> Path:
    tree = tmp_path / "t.yaml"
    tree.write_text(
        f"version: 1\nmain: t\nscorer: crashing\ntrees:\n  t: {{wait: {{duration_s: {duration_s}}}}}\n"
    )
    return tree


def children_of(pid: int) -> set[int]:
    """The live child processes of `pid`, from /proc."""
    found = set()
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                stat = (entry / "stat").read_text()
            except OSError:
                continue
            fields = stat.rsplit(")", 1)[1].split()
            if int(fields[1]) == pid and fields[0] != "Z":
                found.add(int(entry.name))
    return found


def alive(pid: int) -> bool:
    """Whether `pid` runs (a zombie has ended: only its parent has not reaped it)."""
    try:
        return (Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]) != "Z"
    except OSError:
        return False


def wait_gone(marker: str, within_s: float = 5.0) -> set[int]:
    deadline = time.monotonic() + within_s
    while (left := marked_processes(marker)) and time.monotonic() < deadline:
        time.sleep(0.1)
    return left


def start_trials(site: Path, tree: Path, *args: str, **environ: str):
    marker = f"TRRG_TRIALS_TEST={uuid.uuid4().hex}"
    env = environment_with(site, **environ)
    env["TRRG_TRIALS_TEST"] = marker.split("=")[1]
    process = subprocess.Popen(
        [BIN / "trrg-trials", str(tree), "--backend", "mock", *args],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        # a shell running the tests in the background leaves SIGINT ignored in its
        # children, and Python then installs no Ctrl-C handler: give the default back
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    return process, marker


ROW = re.compile(
    r"^\s+(?P<seed>\d+)\s+(?P<tree>\w+)\s+(?P<verdict>\w+)\s+\S+\s+\S+\s+(?P<detail>.*)$"
)


def rows(out: str) -> dict[int, tuple[str, str, str]]:
    return {
        int(m["seed"]): (m["tree"], m["verdict"], m["detail"])
        for m in (ROW.match(line) for line in out.splitlines())
        if m
    }


def test_a_crashing_worker_costs_only_its_seed_and_the_rest_go_on(crashing_site, tmp_path):
    before = children_of(os.getpid())
    process, marker = start_trials(
        crashing_site, write_tree(tmp_path, 0.1), "--seeds", "7", "--workers", "2"
    )
    out, err = process.communicate(timeout=120)
    assert process.returncode == 3, out + err  # trials broke
    table = rows(out)
    assert sorted(table) == list(range(7))
    for seed in (0, 5, 6):
        assert table[seed] == ("success", "success", "survived from 0.00 s")
    assert table[1] == (
        "crash",
        "failure",
        "trial broke: the worker process running it was killed by SIGABRT (Aborted)",
    )
    assert table[2] == (
        "crash",
        "failure",
        "trial broke: the worker process running it was killed by SIGSEGV (Segmentation fault)",
    )
    assert table[3] == (
        "crash",
        "failure",
        "trial broke: the worker process running it was killed by SIGKILL (Killed): out of"
        " memory (the kernel's OOM killer) or kill -9",
    )
    assert table[4] == ("error", "failure", "scorer raised MemoryError: out of memory")
    assert "success rate: 3/7 = 43%" in out and "4 trial(s) broke: see their detail" in out
    assert "Traceback" not in err
    assert children_of(os.getpid()) == before
    assert wait_gone(marker) == set()


def test_with_one_worker_a_crashing_run_costs_only_its_seed(crashing_site, tmp_path):
    """The command runs even a single worker's trials in a process of their own."""
    process, marker = start_trials(crashing_site, write_tree(tmp_path, 0.1), "--seeds", "3")
    out, err = process.communicate(timeout=120)
    assert process.returncode == 3, out + err
    table = rows(out)
    assert table[0] == ("success", "success", "survived from 0.00 s")
    assert table[1][0] == table[2][0] == "crash"
    assert "killed by SIGSEGV" in table[2][2]
    assert "1 worker" in out and "Traceback" not in err
    assert wait_gone(marker) == set()


def test_ctrl_c_stops_every_worker_and_prints_the_partial_table(crashing_site, tmp_path):
    """Seeds 5 and 6 finish at once; 7 to 10 take 20 ms a tick for 500 ticks. Ctrl-C
    while two of those run: both are stopped in the safe stop, the table keeps 5 and 6."""
    before = children_of(os.getpid())
    process, marker = start_trials(
        crashing_site,
        write_tree(tmp_path, 5.0),
        "--seeds",
        "6",
        "--first-seed",
        "5",
        "--workers",
        "2",
        SLOW_FROM_SEED="7",
    )
    out = "".join(process.stdout.readline() for _ in range(4))  # the header and seeds 5, 6
    assert rows(out).keys() == {5, 6}, out
    time.sleep(1.0)  # seeds 7 and 8 are under way
    workers = children_of(process.pid)
    assert len(workers) >= 2  # the two workers (and multiprocessing's resource tracker)
    started = time.monotonic()
    process.send_signal(signal.SIGINT)
    rest, err = process.communicate(timeout=30)
    out += rest
    assert time.monotonic() - started < 10.0
    assert process.returncode == 3, out + err
    assert sorted(rows(out)) == [5, 6]
    assert "interrupted: 2 of 6 seeds done, 2 runs in progress stopped in the safe stop" in out
    assert "success rate: 2/2 = 100%" in out
    assert "Traceback" not in err, err
    assert children_of(os.getpid()) == before
    assert wait_gone(marker) == set()
    assert not any(alive(pid) for pid in workers)


def test_a_killed_trials_command_leaves_no_worker_behind(crashing_site, tmp_path):
    """SIGKILL gives trrg-trials no chance to stop its workers: they notice and stop."""
    process, marker = start_trials(
        crashing_site,
        write_tree(tmp_path, 5.0),
        "--seeds",
        "2",
        "--first-seed",
        "5",
        "--workers",
        "2",
        SLOW_FROM_SEED="5",
    )
    process.stdout.readline()  # the header: the workers are starting
    time.sleep(1.5)
    assert marked_processes(marker) - {process.pid}
    process.kill()
    process.communicate(timeout=10)
    assert wait_gone(marker, within_s=10.0) == set()


def test_ctrl_c_in_one_process_keeps_the_seeds_done(tmp_path):
    """With one worker the runs are in this process: Ctrl-C during seed 2's run ends it in
    the safe stop and the report holds seeds 0 and 1."""
    from types import SimpleNamespace

    from trrg_bt.hooks.manager import load_plugins
    from trrg_bt.hooks.specs import hookimpl
    from trrg_bt.runtime.scoring import Scorer, Verdict
    from trrg_bt.tools.trials import TrialsInterrupted, run_trials

    class PressCtrlC(Scorer):
        def __init__(self, seed):
            self.seed = seed

        def on_tick(self, run):
            if self.seed == 2 and run.tick == 3:
                raise KeyboardInterrupt

        def verdict(self):
            return Verdict(True, 0.0, "survived")

    lab = SimpleNamespace(__name__="ctrl_c_lab")
    lab.trrg_register_scorers = hookimpl(
        lambda scorers: scorers.add(
            "ctrl_c", lambda tree, backend: PressCtrlC(backend.options.seed)
        )
    )
    tree = tmp_path / "t.yaml"
    tree.write_text("version: 1\nmain: t\nscorer: ctrl_c\ntrees:\n  t: {wait: {duration_s: 0.1}}\n")
    shown = []
    with pytest.raises(TrialsInterrupted) as caught:
        run_trials(
            tree,
            range(5),
            backend="mock",
            plugins=load_plugins(extra=[lab]),
            on_result=shown.append,
        )
    interrupted = caught.value
    assert [r.seed for r in interrupted.report.results] == [0, 1] == [r.seed for r in shown]
    assert (interrupted.planned, interrupted.stopped) == (5, 1)
    assert str(interrupted) == "interrupted after 2 of 5 seeds"

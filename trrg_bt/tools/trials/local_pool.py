"""The local engine: trials on worker processes of this machine ("spawn", each loading
the installed plugins itself). A worker that dies (a segfault, an abort, killed, out of
memory) costs only the trial it was running and is replaced; stopping sends the running
ones SIGTERM, which ends their run in the safe stop."""

from __future__ import annotations

import multiprocessing
import os
import signal
import threading
import time
from collections import deque
from collections.abc import Callable
from multiprocessing.connection import Connection, wait
from typing import Any

from trrg_bt.errors import UsageError
from trrg_bt.tools.trials.ordering import Counter, Emit
from trrg_bt.tools.trials.results import CRASH, TrialResult
from trrg_bt.tools.trials.runs import TrialJob, trial_reply

STOP_GRACE_S = 10.0  # how long stopped workers get for their safe stop before SIGKILL


def _serve(conn: Connection, parent_pid: int) -> None:
    """A worker process: trials from the parent, one at a time, until told to stop.

    Ctrl-C reaches the whole process group, so the worker leaves it to the parent, which
    stops a run with SIGTERM (the runner's safe stop). A parent gone without a word
    (killed) is noticed within a second and ends the worker the same way.
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    threading.Thread(target=_end_with_parent, args=(parent_pid,), daemon=True).start()
    while True:
        try:
            job = conn.recv()
        except (EOFError, OSError):
            return
        if job is None:
            return
        try:
            conn.send(trial_reply(job))
        except (BrokenPipeError, OSError):
            return


def _end_with_parent(parent_pid: int) -> None:
    while os.getppid() == parent_pid:
        time.sleep(0.5)
    os.kill(os.getpid(), signal.SIGTERM)


def _died(seed: int, exitcode: int | None) -> TrialResult:
    """The trial of a worker process that ended without replying."""
    if exitcode is not None and exitcode < 0:
        signum = -exitcode
        how = f"was killed by {signal.Signals(signum).name} ({signal.strsignal(signum)})"
        if signum == signal.SIGKILL:
            how += ": out of memory (the kernel's OOM killer) or kill -9"
    else:
        how = f"exited with code {exitcode}"
    problem = f"the worker process running it {how}"
    return TrialResult(seed, CRASH, False, None, f"trial broke: {problem}", error=problem)


class _Worker:
    """One worker process and the trial it is running (None: idle)."""

    def __init__(self, context: Any):
        self.conn, child_end = context.Pipe()
        self.process = context.Process(
            target=_serve, args=(child_end, os.getpid()), name="trrg-trials worker", daemon=True
        )
        self.process.start()
        child_end.close()
        self.job: TrialJob | None = None

    def give(self, job: TrialJob) -> bool:
        """Send `job`; False if the process is gone (the job did not start)."""
        try:
            self.conn.send(job)
        except (BrokenPipeError, OSError):
            return False
        self.job = job
        return True

    def close(self) -> None:
        """Free the pipe and the process handle of a worker that has ended."""
        self.conn.close()
        self.process.close()

    def reply(self) -> tuple[str, Any] | None:
        """The worker's reply if one has come, None if it has not; EOFError if it died."""
        if not self.conn.poll():
            return None
        return self.conn.recv()


def run_pool(jobs: list[TrialJob], workers: int, emit: Emit, stopped: Counter) -> None:
    """Run `jobs` on `workers` processes; a process that dies costs only its own trial."""
    context = multiprocessing.get_context("spawn")
    waiting = deque(jobs)
    pool: list[_Worker] = []
    restore_sigterm = sigterm_interrupts()
    try:
        pool = [_Worker(context) for _ in range(workers)]
        while waiting or any(w.job is not None for w in pool):
            for worker in pool:
                if worker.job is None and waiting and worker.give(waiting[0]):
                    waiting.popleft()  # (a worker dead before it took the job is replaced below)
            busy = [w for w in pool if w.job is not None]
            wait([w.conn for w in busy] + [w.process.sentinel for w in pool])
            for worker in list(pool):
                try:
                    reply = worker.reply()
                except (EOFError, OSError):
                    reply = None
                if reply is not None:
                    job, worker.job, (kind, payload) = worker.job, None, reply
                    if kind == "usage":
                        raise UsageError(payload)
                    emit.add(job, payload)
                elif not worker.process.is_alive():
                    worker.process.join()
                    if worker.job is not None:
                        emit.add(
                            worker.job, _died(worker.job.options.seed, worker.process.exitcode)
                        )
                    worker.close()
                    pool.remove(worker)
                    if waiting:
                        pool.append(_Worker(context))
    finally:
        stopped.count += _stop_workers(pool, emit)
        restore_sigterm()


def _stop_workers(pool: list[_Worker], emit: Emit) -> int:
    """End every worker: each is told to go, and running ones get SIGTERM first (their run
    ends in the safe stop); a trial that finished meanwhile is kept. After STOP_GRACE_S the
    rest are killed. Ctrl-C is held off meanwhile. Returns the runs stopped."""
    held = hold_ctrl_c()
    stopped = 0
    try:
        for worker in pool:
            if worker.job is not None and worker.process.is_alive():
                worker.process.terminate()
            try:
                worker.conn.send(None)  # read once the stopped run has replied
            except (BrokenPipeError, OSError):
                pass
        deadline = time.monotonic() + STOP_GRACE_S
        for worker in pool:
            worker.process.join(max(0.0, deadline - time.monotonic()))
            if worker.process.is_alive():
                worker.process.kill()
                worker.process.join()
            if worker.job is not None:
                try:
                    reply = worker.reply()
                except (EOFError, OSError):
                    reply = None
                if reply is not None and reply[0] == "result" and reply[1].outcome != "aborted":
                    emit.add(worker.job, reply[1])
                else:
                    stopped += 1
            worker.close()
    finally:
        held()
    return stopped


def sigterm_interrupts() -> Callable[[], None]:
    """SIGTERM stops the trials as Ctrl-C does (main thread only); returns the undo."""
    if threading.current_thread() is not threading.main_thread():
        return lambda: None

    def interrupt(signum, frame):
        raise KeyboardInterrupt("terminated (SIGTERM)")

    previous = signal.signal(signal.SIGTERM, interrupt)
    return lambda: signal.signal(signal.SIGTERM, previous)


def hold_ctrl_c() -> Callable[[], None]:
    if threading.current_thread() is not threading.main_thread():
        return lambda: None
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    return lambda: signal.signal(signal.SIGINT, previous)

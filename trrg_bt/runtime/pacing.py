"""Ticks on the wall clock for real-time backends: each tick starts one period after the
last, a tick whose own work takes longer than its budget is an overrun, and a run of
overruns is a fault, since a hand whose loop has fallen behind is no longer controlled.

Inside `with pacer:` the budget is also watched from within the tick: an alarm at the
budget names what was running (a node blocked in `update()` never gets back to the end
of its tick to be judged), and on a real-time backend a node that blocks its tick for as
long as a run of overruns would take is ended there, by raising `BlockedTick` out of it.
"""

from __future__ import annotations

import logging
import signal
import threading
import time
from collections.abc import Callable
from types import FrameType

from trrg_bt.errors import DriverFault

log = logging.getLogger(__name__)

# What was running when a tick's budget ran out: (node path or None, words for a person).
Culprit = tuple[str | None, str]
Locate = Callable[[FrameType | None], Culprit]
OUTSIDE_THE_TREE: Culprit = (None, "the runner's device reads and writes, sensors or observers")


def outside_the_tree(frame: FrameType | None) -> Culprit:
    """The runner's own work, with the function that was running in it."""
    if frame is None:
        return OUTSIDE_THE_TREE
    module = frame.f_globals.get("__name__", "?")
    return None, f"{OUTSIDE_THE_TREE[1]} (in {module}.{frame.f_code.co_name})"


class BlockedTick(BaseException):
    """A tick blocked for as long as the overruns that end a run would take.

    A BaseException, as KeyboardInterrupt is: it is raised inside the blocked code, and a
    behaviour's own `except Exception` must not swallow it.
    """

    def __init__(self, message: str, path: str | None):
        super().__init__(message)
        self.path = path


class Pacer:
    """Sleeps out each tick's period; counts the ticks that overran `budget_s`.

    `overruns_to_stop` overruns in a row raise DriverFault (None: never). With `realtime`
    False (a simulated backend) `end_tick` neither judges nor sleeps: only the watch of
    `with pacer:` reports a tick still working after `budget_s`.
    """

    def __init__(
        self,
        period_s: float,
        budget_s: float | None = None,
        overruns_to_stop: int | None = None,
        realtime: bool = True,
        locate: Locate | None = None,
    ):
        self.period_s = period_s
        self.budget_s = period_s if budget_s is None else budget_s
        self.overruns_to_stop = overruns_to_stop
        self.realtime = realtime
        self.locate = locate
        self.overruns = 0
        self.overruns_in_a_row = 0
        self.tick = 0
        self.slow: Culprit | None = None  # what was running when this tick's budget ran out
        self.reported: set[str] = set()  # what has been warned about (once each)
        self._watching = False
        self._previous_handler = None
        self._tick_start = time.perf_counter()
        self._next_start = self._tick_start

    @property
    def blocked_limit_s(self) -> float | None:
        """How long one tick may work before a real-time run is ended from inside it: the
        least time `overruns_to_stop` overrunning ticks in a row would take."""
        if not self.realtime or self.overruns_to_stop is None:
            return None
        return self.overruns_to_stop * max(self.period_s, self.budget_s)

    # --- the watch from inside the tick (SIGALRM) ---------------------------------------
    def __enter__(self) -> Pacer:
        """Watch ticks with a SIGALRM at the budget. Only the main thread gets signals, and
        an alarm someone else has set is left alone: otherwise ticks are judged at their
        end only."""
        if (
            hasattr(signal, "setitimer")  # not on Windows
            and threading.current_thread() is threading.main_thread()
            and signal.getitimer(signal.ITIMER_REAL) == (0.0, 0.0)
        ):
            self._previous_handler = signal.signal(signal.SIGALRM, self._on_alarm)
            self._watching = True
        return self

    def __exit__(self, *exc) -> bool:
        if self._watching:
            signal.setitimer(signal.ITIMER_REAL, 0.0)
            signal.signal(signal.SIGALRM, self._previous_handler)
            self._watching = False
        return False

    def _on_alarm(self, signum: int, frame: FrameType | None) -> None:
        worked_s = time.perf_counter() - self._tick_start
        culprit = (self.locate or outside_the_tree)(frame)
        if self.slow is None:
            self.slow = culprit
            once_for = culprit[0] or OUTSIDE_THE_TREE[1]  # each node, and the runner's work
            if once_for not in self.reported:
                self.reported.add(once_for)
                log.warning(
                    "tick %d: %s still working %.0f ms into the tick (tick budget %g ms)",
                    self.tick,
                    culprit[1],
                    worked_s * 1000,
                    self.budget_s * 1000,
                )
        limit_s = self.blocked_limit_s
        if limit_s is None:
            return
        path, where = culprit
        if worked_s >= limit_s - 1e-4 and path is not None:
            raise BlockedTick(
                f"{where} blocked tick {self.tick} for {worked_s * 1000:.0f} ms, as long as"
                f" {self.overruns_to_stop} overrunning ticks in a row: the control loop cannot"
                " keep its rate",
                path,
            )
        # Device reads and writes have their drivers' own time limits and faults: look
        # again a period later, in case the tree is what keeps the tick.
        signal.setitimer(signal.ITIMER_REAL, max(limit_s - worked_s, self.period_s))

    # --- the tick ------------------------------------------------------------------------
    def start_tick(self) -> None:
        """Mark the start of a tick's work (and set the alarm at its budget)."""
        self.tick += 1
        self.slow = None
        self._tick_start = time.perf_counter()
        if self._watching:
            signal.setitimer(signal.ITIMER_REAL, self.budget_s)

    def end_tick(self) -> None:
        """Judge the tick's work against the budget, then sleep until the next tick starts."""
        if self._watching:
            signal.setitimer(signal.ITIMER_REAL, 0.0)
        if not self.realtime:
            return
        now = time.perf_counter()
        worked_s = now - self._tick_start
        if worked_s > self.budget_s:
            self.overruns += 1
            self.overruns_in_a_row += 1
            if (
                self.overruns_to_stop is not None
                and self.overruns_in_a_row >= self.overruns_to_stop
            ):
                where = f", while {self.slow[1]} was running" if self.slow else ""
                raise DriverFault(
                    f"{self.overruns_in_a_row} ticks in a row took longer than their"
                    f" {self.budget_s * 1000:g} ms budget (the last {worked_s * 1000:.1f} ms"
                    f"{where}): the control loop cannot keep its rate"
                )
        else:
            self.overruns_in_a_row = 0
        self._next_start += self.period_s
        slack = self._next_start - now
        if slack > 0:
            time.sleep(slack)
        else:
            self._next_start = now  # fallen behind: start afresh rather than catch up

"""Every command the mock devices received, with simulated time: what tests check.

The safe stop, the order of arm moves and the roller speeds a tree sent are all
visible here, without touching the tree.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from trrg_bt.hal import HandCommand


@dataclass(frozen=True)
class CommandRecord:
    """One call: `device` is "hand" or "arm", `call` the method name.

    For the hand, `args` is {"command": HandCommand}; for the arm, the call's arguments.
    """

    time_s: float
    device: str
    call: str
    args: dict[str, Any]


class CommandLog(list[CommandRecord]):
    """A plain list of `CommandRecord`s, plus the filters tests need."""

    def record(self, time_s: float, device: str, call: str, args: dict[str, Any]) -> None:
        self.append(CommandRecord(time_s, device, call, dict(args)))

    def hand_commands(self) -> list[HandCommand]:
        return [r.args["command"] for r in self if r.device == "hand"]

    def arm_calls(self, call: str | None = None) -> list[CommandRecord]:
        return [r for r in self if r.device == "arm" and (call is None or r.call == call)]

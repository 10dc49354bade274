"""The person at the hand, at this terminal, for the calibrations that need one
(`trrg-calibrate ... --backend hardware`): what they are told and asked goes to stderr
(stdout keeps the command's result), their answer is a line on stdin."""

from __future__ import annotations

import sys
from typing import TextIO


class TerminalPerson:
    """`sensors.calibration.guided.Person` on a terminal's stdin and stderr."""

    def __init__(self, stdin: TextIO | None = None, stderr: TextIO | None = None):
        self.stdin = stdin if stdin is not None else sys.stdin
        self.stderr = stderr if stderr is not None else sys.stderr

    def say(self, text: str) -> None:
        print(text, file=self.stderr, flush=True)

    def ask(self, text: str) -> str:
        """Print `text` and wait for a line; EOFError when stdin is closed."""
        print(f"{text} > ", end="", file=self.stderr, flush=True)
        line = self.stdin.readline()
        if not line:
            print(file=self.stderr, flush=True)
            raise EOFError("stdin closed")
        return line.rstrip("\r\n")

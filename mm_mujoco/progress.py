"""Progress of a long step: a bar on a terminal, a short line every few seconds elsewhere.

A bar that counts simulated seconds against ``t_max`` stops at 16 % when a run arrives at 95 s
of 600; :meth:`Progress.close` ends it at the outcome instead (the bar jumps to its end and says
what happened). Off a terminal (a log, CI) nothing redraws, so a line is printed every
:data:`LINE_EVERY_S` seconds of wall time, and one at the end.
"""

from __future__ import annotations

import os
import sys
import time
from typing import Any, TextIO

LINE_EVERY_S = 5.0  # [s] wall time between progress lines when output is not a terminal


def on_terminal(stream: TextIO | None = None) -> bool:
    """Whether ``stream`` (stderr) is an interactive terminal outside CI."""
    stream = sys.stderr if stream is None else stream
    return stream.isatty() and not os.environ.get("CI")


class Progress:
    """Progress of ``label`` towards ``total`` (``unit`` each): ``update(done)`` with the amount
    done so far (not an increment), ``close(outcome)`` at the end.

    ``stream`` defaults to stderr; ``every_s`` is the interval between lines off a terminal;
    ``bound``: ``total`` is only an upper bound (a run's ``t_max``); ``bar`` forces the bar on or off.
    """

    def __init__(self, label: str, total: float, unit: str, *, stream: TextIO | None = None,
                 every_s: float = LINE_EVERY_S, bar: bool | None = None, bound: bool = False) -> None:  # fmt: skip
        self.label, self.total, self.unit = label, float(total), unit
        self.stream = sys.stderr if stream is None else stream
        self.every_s = every_s
        self.bound = bound  # total is an upper bound (t_max), not the amount to do
        self.done = 0.0
        self.closed = False
        self._start = self._last_line = time.monotonic()
        self._bar: Any = None
        if on_terminal(self.stream) if bar is None else bar:
            from tqdm import tqdm

            self._bar = tqdm(total=round(self.total, 1), desc=label, unit=unit, leave=False, file=self.stream,
                             bar_format="{desc} {percentage:3.0f}%|{bar}| {n:.1f}/{total:.0f} " + unit
                             + " [{elapsed}<{remaining}]")  # fmt: skip

    def __call__(self, done: float) -> None:
        """The same as :meth:`update`: a Progress is the ``progress`` callback of a simulation."""
        self.update(done)

    def update(self, done: float) -> None:
        """The amount done so far."""
        if self.closed:
            return
        step = done - self.done
        if self._bar is not None:
            if step >= 0.1 or done >= self.total:
                self._bar.update(round(step, 1))
                self.done = done
            return
        self.done = done
        now = time.monotonic()
        if now - self._last_line >= self.every_s:
            self._last_line = now
            of = "of at most" if self.bound else "of"
            self._line(f"{round(done, 1):g} {of} {round(self.total, 1):g} {self.unit}")

    def close(self, outcome: str = "done") -> None:
        """End the bar at ``outcome`` (full, whatever was counted); off a terminal, one last line.
        Later calls do nothing."""
        if self.closed:
            return
        self.closed = True
        elapsed = time.monotonic() - self._start
        if self._bar is not None:
            self._bar.total = self._bar.n if self._bar.n > 0 else 1
            self._bar.set_description_str(f"{self.label}: {outcome}")
            self._bar.refresh()
            self._bar.close()
            self._bar = None
        elif elapsed >= self.every_s:  # a quick step needs no closing line
            self._line(outcome)

    def _line(self, text: str) -> None:
        elapsed = time.monotonic() - self._start
        print(f"{self.label}: {text} ({elapsed:.0f} s)", file=self.stream, flush=True)

    def __enter__(self) -> Progress:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close("interrupted" if exc[0] is not None else "done")


def run_outcome(run: Any) -> str:
    """How a run ended, for the end of its bar: ``reached at t = 95.4 s``."""
    return f"{run.outcome} at t = {run.t_final:.1f} s"

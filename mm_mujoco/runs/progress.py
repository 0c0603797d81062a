"""Progress of a long step: a bar on a terminal, a short line every few seconds elsewhere.

A bar that counts simulated seconds against ``t_max`` stops at 16 % when a run arrives at 95 s
of 600; :meth:`Progress.close` ends it at the outcome instead (the bar jumps to its end and says
what happened). Off a terminal (a log, CI) nothing redraws, so a line is written every
:data:`LINE_EVERY_S` seconds of wall time, and one at the end.

Only the CLI makes Progress objects; library functions that report progress take one as an
argument (None: silent) and never write to the terminal on their own.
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
    done so far (not an increment; ``total`` may be given there when only then known),
    ``close(outcome)`` at the end. The clock starts at the first update.

    ``stream`` defaults to stderr; ``every_s`` is the interval between lines off a terminal;
    ``bound``: ``total`` is only an upper bound (a run's ``t_max``); ``bar`` forces the bar on or off.
    """

    def __init__(
        self,
        label: str,
        total: float,
        unit: str,
        *,
        stream: TextIO | None = None,
        every_s: float = LINE_EVERY_S,
        bar: bool | None = None,
        bound: bool = False,
    ) -> None:
        self.label, self.total, self.unit = label, float(total), unit
        self.stream = sys.stderr if stream is None else stream
        self.every_s = every_s
        self.bound = bound
        self.done = 0.0
        self.closed = False
        self._want_bar = on_terminal(self.stream) if bar is None else bar
        self._bar: Any = None
        self._start: float | None = None
        self._last_line = 0.0

    def __call__(self, done: float, total: float | None = None) -> None:
        """The same as :meth:`update`: a Progress is the ``progress`` callback of a simulation."""
        self.update(done, total)

    def _begin(self) -> None:
        self._start = self._last_line = time.monotonic()
        if self._want_bar:
            from tqdm import tqdm

            fmt = (
                "{desc} {percentage:3.0f}%|{bar}| {n:.1f}/{total:.0f} "
                + self.unit
                + " [{elapsed}<{remaining}]"
            )
            self._bar = tqdm(total=round(self.total, 1), desc=self.label, unit=self.unit, leave=False,
                             file=self.stream, bar_format=fmt)  # fmt: skip

    def update(self, done: float, total: float | None = None) -> None:
        """The amount done so far (and the total, when it is known only now)."""
        if self.closed:
            return
        if total is not None:
            self.total = float(total)
        if self._start is None:
            self._begin()
        if self._bar is not None:
            step = done - self.done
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

    def note(self, text: str) -> None:
        """One line ``label: text`` now, above the bar on a terminal (e.g. what a step will take;
        after :meth:`close` too, for what follows the step)."""
        if self._bar is not None:
            self._bar.write(f"{self.label}: {text}", file=self.stream)
        else:
            self.stream.write(f"{self.label}: {text}\n")
            self.stream.flush()

    def close(self, outcome: str = "done") -> None:
        """End the bar at ``outcome`` (full, whatever was counted); off a terminal, one last line
        when the step took longer than one interval. Later calls do nothing."""
        if self.closed:
            return
        self.closed = True
        if self._bar is not None:
            self._bar.total = self._bar.n if self._bar.n > 0 else 1
            self._bar.set_description_str(f"{self.label}: {outcome}")
            self._bar.refresh()
            self._bar.close()
            self._bar = None
        elif self._start is not None and time.monotonic() - self._start >= self.every_s:
            self._line(outcome)

    def _line(self, text: str) -> None:
        elapsed = time.monotonic() - (self._start or time.monotonic())
        self.stream.write(f"{self.label}: {text} ({elapsed:.0f} s)\n")
        self.stream.flush()

    def __enter__(self) -> Progress:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close("interrupted" if exc[0] is not None else "done")


def run_outcome(run: Any) -> str:
    """How a run ended, for the end of its bar: ``reached at t = 95.4 s``."""
    return f"{run.outcome} at t = {run.t_final:.1f} s"


def progress_enabled() -> bool:
    """Progress bars only on a terminal (stderr), never in CI (the batch's bar asks here)."""
    return on_terminal()

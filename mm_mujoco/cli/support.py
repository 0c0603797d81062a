"""What the ``mm-mujoco`` command needs around its verbs: one-line usage errors, signals as
exceptions.

SIGTERM and SIGHUP are turned into :class:`Terminated` (a KeyboardInterrupt, as Ctrl-C's SIGINT
already is), so every ``with``/``finally`` clean-up of the library (temporary files, a run folder's
staging folder, its lock) runs on those exit paths too, instead of the process dying mid-write.
"""

from __future__ import annotations

import argparse
import contextlib
import signal
from collections.abc import Iterator
from typing import NoReturn

EXIT_BAD_INPUT = 2
_SIGNALS = tuple(s for s in (getattr(signal, "SIGTERM", None), getattr(signal, "SIGHUP", None)) if s)


class Terminated(KeyboardInterrupt):
    """The process was asked to stop by a signal; ``signum`` says which."""

    def __init__(self, signum: int) -> None:
        super().__init__(f"signal {signal.Signals(signum).name}")
        self.signum = signum

    @property
    def exit_status(self) -> int:
        return 128 + self.signum


def _raise(signum: int, frame: object) -> NoReturn:
    raise Terminated(signum)


@contextlib.contextmanager
def signals_as_exceptions() -> Iterator[None]:
    """Within the block, SIGTERM and SIGHUP raise :class:`Terminated` in the main thread."""
    try:
        previous = {s: signal.signal(s, _raise) for s in _SIGNALS}
    except ValueError:  # not the main thread: leave the handlers alone
        yield
        return
    try:
        yield
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)


def interrupt_behind(exc: BaseException) -> KeyboardInterrupt | None:
    """The interrupt ``exc`` stands for, if any: a signal that arrives while a numba-compiled
    function runs raises from its handler inside the call, and the dispatcher reports that as
    ``SystemError: CPUDispatcher(...) returned a result with an exception set`` with the
    KeyboardInterrupt/:class:`Terminated` as its cause (seen with SIGTERM during the ODE's
    per-sample signals)."""
    seen: set[int] = set()
    current: BaseException | None = exc
    while current is not None and id(current) not in seen:
        if isinstance(current, KeyboardInterrupt):
            return current
        seen.add(id(current))
        current = current.__cause__ or current.__context__
    return None


def interrupt_status(exc: KeyboardInterrupt) -> int:
    """Exit status for an interrupt: 128 + the signal number (130 for Ctrl-C)."""
    return exc.exit_status if isinstance(exc, Terminated) else 130


class OneLineParser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are one line naming the verb, plus where help is."""

    def error(self, message: str) -> NoReturn:
        first = message.strip().splitlines()[0] if message.strip() else "bad arguments"
        self.exit(EXIT_BAD_INPUT, f"{self.prog}: error: {first} (see {self.prog} --help)\n")


__all__ = ["OneLineParser", "Terminated", "interrupt_behind", "interrupt_status", "signals_as_exceptions"]

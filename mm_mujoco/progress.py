"""Whether to show progress, and the bar over simulated time: one owner for both (the CLI verbs
and the renderer ask here)."""

from __future__ import annotations

import os
import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager

SIM_BAR_STEP = 0.1  # [sim s] the bar moves in steps of this much simulated time


def progress_enabled() -> bool:
    """Progress bars only on a terminal (stderr), never in CI."""
    return sys.stderr.isatty() and not os.environ.get("CI")


@contextmanager
def sim_progress(total: float, label: str) -> Iterator[Callable[[float], None] | None]:
    """A tqdm bar over simulated time [s] on a terminal, yielding its ``update(t)``; None otherwise."""
    if not progress_enabled():
        yield None
        return
    from tqdm import tqdm

    bar_format = "{desc} {percentage:3.0f}%|{bar}| {n:.1f}/{total:.0f} sim s [{elapsed}<{remaining}]"
    with tqdm(total=round(total, 1), desc=label, unit="sim s", leave=False, bar_format=bar_format) as bar:
        last = [0.0]

        def update(t: float) -> None:
            if t - last[0] >= SIM_BAR_STEP:
                bar.update(round(t - last[0], 1))
                last[0] = t

        yield update

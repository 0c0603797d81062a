"""Frames drawn in this process or split over worker processes (the parallel half of
:mod:`mm_mujoco.render.video`).

The parent computes every frame's :class:`~mm_mujoco.render.scene.FrameSpec` (pose, overlay
geoms, text); drawing is a pure function of the spec, the model and the layout, so any process
can draw any frame. With ``workers`` > 1 a pool of spawned processes (each its own GL context,
llvmpipe limited to one thread per worker unless ``LP_NUM_THREADS`` says otherwise) draws chunks
of consecutive frames; the parent takes the results back in frame order, so the encoder sees
the same pixels in the same order as with one process (a test checks them bit for bit).
"""

from __future__ import annotations

import multiprocessing
import os
import threading
from collections import deque
from collections.abc import Iterable, Iterator, Sequence
from concurrent.futures import Future, ProcessPoolExecutor
from typing import Any

import numpy as np

from mm_mujoco.config import bounds
from mm_mujoco.errors import ConfigError, RenderError
from mm_mujoco.render.scene import FrameRenderer, FrameSpec, Layout, LegendEntry

CHUNK_FRAMES = 4  # frames per task: few enough to keep workers level, enough to amortise the IPC
START_TIMEOUT_S = 300.0  # [s] the longest a worker waits for the others to start
AHEAD_PER_WORKER = 3  # tasks in flight per worker (bounds the parent's memory: ~3 × 4 × 2.7 MB)


def available_cores() -> int:
    """The cores this process may run on (the default number of render workers)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on Linux
        return max(1, os.cpu_count() or 1)


def check_workers(workers: Any) -> int:
    """``workers`` (``--render-workers``): a whole number ≥ 1 (None: :func:`available_cores`)."""
    if workers is None:
        return available_cores()
    try:
        return bounds.workers(workers)
    except ConfigError as exc:
        raise RenderError(str(exc)) from None


class Drawing:
    """What every process needs to draw: the model, the frame size, the layouts (one per video
    file), the legend, the GL backend, the scene capacity for overlay geoms, the geom groups."""

    def __init__(
        self,
        model: Any,
        size: tuple[int, int],
        layouts: Sequence[Layout],
        legend: Sequence[LegendEntry],
        gl: str | None,
        extra_geoms: int,
        groups: Sequence[int] = (),
    ) -> None:
        self.model, self.size, self.layouts = model, size, tuple(layouts)
        self.legend, self.gl, self.extra_geoms = tuple(legend), gl, extra_geoms
        self.groups = tuple(groups)  # geom groups to show beyond MuJoCo's default 0-2

    def renderer(self) -> FrameRenderer:
        renderer = FrameRenderer(self.model, self.size, gl=self.gl, extra_geoms=self.extra_geoms)
        for group in self.groups:
            renderer.option.geomgroup[group] = 1
        return renderer

    def draw(self, renderer: FrameRenderer, spec: FrameSpec) -> tuple[np.ndarray, ...]:
        """One frame per layout, bottom row first."""
        return tuple(renderer.draw_frame(layout, spec, self.legend) for layout in self.layouts)


# ---------------------------------------------------------------------------------------------
# worker side (module globals: one renderer per worker process)
# ---------------------------------------------------------------------------------------------

_WORKER: dict[str, Any] = {}


def _init_worker(drawing: Drawing, ready: Any) -> None:
    # one llvmpipe thread per worker: the workers already fill the cores
    os.environ.setdefault("LP_NUM_THREADS", "1")
    try:
        _WORKER["renderer"] = drawing.renderer()
        _WORKER["drawing"] = drawing
    except Exception as exc:  # noqa: BLE001 — reported by the first task, as a RenderError
        _WORKER["error"] = f"{exc}"
    try:  # every worker up before any takes a task: the warm-up tasks then mean "all ready"
        ready.wait(timeout=START_TIMEOUT_S)
    except threading.BrokenBarrierError:
        pass  # a worker that never came up: its pool reports it (BrokenProcessPool)


def _worker_renderer() -> tuple[Drawing, FrameRenderer]:
    if "error" in _WORKER:
        raise RenderError(_WORKER["error"])
    return _WORKER["drawing"], _WORKER["renderer"]


def _ready() -> str:
    """A warm-up task: the worker's GL backend (or its start-up error, raised)."""
    return _worker_renderer()[1].gl_backend


def _draw_chunk(specs: Sequence[FrameSpec]) -> list[tuple[np.ndarray, ...]]:
    drawing, renderer = _worker_renderer()
    return [drawing.draw(renderer, spec) for spec in specs]


def _call(function: Any, *args: Any) -> Any:
    """Run ``function(renderer, *args)`` in a worker (e.g. the keyframes still)."""
    return function(_worker_renderer()[1], *args)


# ---------------------------------------------------------------------------------------------
# parent side
# ---------------------------------------------------------------------------------------------


class FrameSource:
    """Draws frames for a :class:`Drawing` with ``workers`` processes (1: in this process).

    The pool starts at construction and its workers make their GL contexts in the background,
    so a caller can start it before simulating and have the workers ready when frames are due.
    """

    def __init__(self, drawing: Drawing, workers: int = 1) -> None:
        self.drawing = drawing
        self.workers = workers
        self._renderer: FrameRenderer | None = None
        self._pool: ProcessPoolExecutor | None = None
        self._warm: list[Future[str]] = []
        if workers > 1:
            context = multiprocessing.get_context("spawn")  # a fresh process: no inherited GL state
            ready = context.Barrier(workers)
            self._pool = ProcessPoolExecutor(
                workers, mp_context=context, initializer=_init_worker, initargs=(drawing, ready)
            )
            self._warm = [self._pool.submit(_ready) for _ in range(workers)]
        else:
            self._renderer = drawing.renderer()

    @property
    def gl_backend(self) -> str:
        """The GL backend, once every worker is ready (raises a worker's start-up error)."""
        if self._renderer is not None:
            return self._renderer.gl_backend
        return [self._result(warm) for warm in self._warm][0]

    def frames(self, specs: Iterable[FrameSpec]) -> Iterator[tuple[np.ndarray, ...]]:
        """The frames of ``specs`` in order, one array per layout, bottom row first."""
        if self._renderer is not None:
            for spec in specs:
                yield self.drawing.draw(self._renderer, spec)
            return
        assert self._pool is not None
        for warm in self._warm:
            self._result(warm)
        pending: deque[Future[list[tuple[np.ndarray, ...]]]] = deque()
        for chunk in _chunks(specs, CHUNK_FRAMES):
            pending.append(self._pool.submit(_draw_chunk, chunk))
            if len(pending) >= AHEAD_PER_WORKER * self.workers:
                yield from self._result(pending.popleft())
        while pending:
            yield from self._result(pending.popleft())

    def call(self, function: Any, *args: Any) -> Any:
        """``function(renderer, *args)`` on a renderer of this source (a worker's, with a pool);
        ``function`` must be importable (a module-level function)."""
        if self._renderer is not None:
            return function(self._renderer, *args)
        assert self._pool is not None
        return self._result(self._pool.submit(_call, function, *args))

    @staticmethod
    def _result(future: Future[Any]) -> Any:
        try:
            return future.result()
        except RenderError:
            raise
        except Exception as exc:  # a worker died (BrokenProcessPool) or failed unexpectedly
            raise RenderError(f"render worker failed: {type(exc).__name__}: {exc}") from exc

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None

    def __enter__(self) -> FrameSource:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _chunks(specs: Iterable[FrameSpec], size: int) -> Iterator[list[FrameSpec]]:
    chunk: list[FrameSpec] = []
    for spec in specs:
        chunk.append(spec)
        if len(chunk) == size:
            yield chunk
            chunk = []
    if chunk:
        yield chunk

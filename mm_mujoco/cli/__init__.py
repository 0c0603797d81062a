"""The ``mm-mujoco`` command: argument parsing only; every verb calls a library function."""

from __future__ import annotations

import argparse
import errno
import re
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from mm_mujoco.api import BACKENDS
from mm_mujoco.cli.support import (
    OneLineParser,
    interrupt_behind,
    interrupt_status,
    signals_as_exceptions,
)
from mm_mujoco.errors import MmError
from mm_mujoco.render.options import MAX_FRAMES, VIDEO_MIN_S, VIDEO_SECONDS
from mm_mujoco.runs.progress import Progress, progress_enabled, run_outcome
from mm_mujoco.sim.platforms import platform_names

if TYPE_CHECKING:
    from mm_mujoco.render.options import VideoOptions

EXIT_OK, EXIT_INTERNAL, EXIT_BAD_INPUT = 0, 1, 2
# OSErrors that are the machine's state, not a bug: a path the command cannot write or read
_IO_FAULTS = frozenset({errno.EROFS, errno.EACCES, errno.EPERM, errno.ENOSPC, errno.EDQUOT,
                        errno.ENAMETOOLONG, errno.EFBIG, errno.EIO, errno.ENOTDIR, errno.EISDIR})  # fmt: skip


def _scenario_args(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "config", nargs="?", default=None,
        help="scenario YAML, or a bundled config's name (mm-mujoco configs lists them; "
        "default: paper_3mm, the paper's scenario)",
    )  # fmt: skip
    parser.add_argument("--seed", type=int, help="replace obstacles.random.seed")
    parser.add_argument(
        "--set", dest="overrides", action="append", default=[], metavar="KEY.PATH=VALUE",
        help="override one scenario value (YAML syntax), e.g. --set gains.delta=100; repeatable",
    )  # fmt: skip


def _video_args(parser: argparse.ArgumentParser, *, force: bool = False) -> None:
    parser.add_argument(
        "--layout", choices=("split", "inset", "single"), default=None,
        help="split (default): the workspace and the robot close up side by side; inset: the "
        "overview with a close-up inset; single: one camera (--camera)",
    )  # fmt: skip
    parser.add_argument(
        "--camera", nargs="+", default=None, metavar="NAME",
        help="single-camera videos video-NAME.mp4: overview, track and/or chase",
    )  # fmt: skip
    parser.add_argument("--size", default="1280x720", help="frame size WxH (default 1280x720)")
    parser.add_argument("--fps", type=int, default=30, help="frames per second (default 30)")
    parser.add_argument(
        "--speed", type=float, default=None,
        help=f"simulated seconds per video second (default: from the run's duration, a "
        f"{VIDEO_MIN_S:g}-{VIDEO_SECONDS:g} s video; real time for a run under {VIDEO_SECONDS:g} s); "
        f"at most {MAX_FRAMES} frames",
    )  # fmt: skip
    parser.add_argument(
        "--trail", action=argparse.BooleanOptionalAction, default=True,
        help="draw the end-effector trail (default on)",
    )  # fmt: skip
    parser.add_argument(
        "--discs", action=argparse.BooleanOptionalAction, default=False,
        help="draw every body's protective disc",
    )  # fmt: skip
    parser.add_argument(
        "--render-workers", dest="render_workers", type=int, default=None, metavar="N",
        help="processes that render frames (default: the cores available)",
    )  # fmt: skip
    if force:
        parser.add_argument("--force", action="store_true", help="replace an existing video of that name")


def _version_line() -> str:
    import platform

    from mm_mujoco.runs.provenance import dependency_versions, package_version

    deps = ", ".join(f"{name} {version}" for name, version in dependency_versions().items())
    return f"mm-mujoco {package_version()} ({deps}; Python {platform.python_version()})"


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(
        prog="mm-mujoco",
        formatter_class=argparse.RawDescriptionHelpFormatter,  # keeps --version on one line
        description="Lyapunov-based control of an n-link mobile manipulator: ideal ODE model and MuJoCo physics.",
    )
    parser.add_argument("--debug", action="store_true", help="show tracebacks of internal errors")
    parser.add_argument("--version", action="version", version=_version_line())
    verbs = parser.add_subparsers(dest="verb", required=True, metavar="VERB")

    run = verbs.add_parser("run", help="simulate one scenario into a run directory")
    _scenario_args(run)
    run.add_argument("--backend", choices=BACKENDS.names(), default="ode")
    run.add_argument("--platform", choices=platform_names(), default=None,
                     help="MuJoCo platform variant (default: mujoco.platform of the scenario)")  # fmt: skip
    run.add_argument("--out", type=Path, default=None, metavar="DIR",
                     help="run directory (default runs/<config>-<backend>)")  # fmt: skip
    run.add_argument("--video", action="store_true", help="render video.mp4 while simulating (mujoco)")
    run.add_argument("--no-figures", dest="figures", action="store_false", help="skip the figures")
    _video_args(run)

    model = verbs.add_parser("model", help="write the scenario's MuJoCo model as one XML file")
    _scenario_args(model)
    model.add_argument("-o", "--output", type=Path, required=True, help="FILE.xml")
    model.add_argument("--platform", choices=platform_names(), default=None)

    render = verbs.add_parser("render", help="render a finished MuJoCo run from its recorded qpos")
    render.add_argument("run_dir", type=Path)
    _video_args(render, force=True)

    compare = verbs.add_parser("compare", help="compare MuJoCo physics against the ideal ODE model")
    _scenario_args(compare)
    compare.add_argument("--out", type=Path, default=None, metavar="DIR",
                         help="output directory (default runs/<config>-compare)")  # fmt: skip
    compare.add_argument("--platform", choices=(*platform_names(), "both"), default="both")

    view = verbs.add_parser("view", help="watch the controller drive the robot in MuJoCo's viewer")
    _scenario_args(view)
    view.add_argument("--platform", choices=platform_names(), default=None)
    view.add_argument("--duration", type=float, default=None, metavar="SECONDS",
                      help="close the viewer after this much wall time (default: when closed)")  # fmt: skip
    view.add_argument("--speed", type=float, default=1.0, help="simulated s per wall s (default 1)")

    verbs.add_parser("configs", help="list the bundled configs, which run, compare and batch take by name")

    batch = verbs.add_parser("batch", help="run a sweep of scenarios from a batch YAML")
    batch.add_argument("batch_file", type=Path, help="batch YAML, or a bundled batch's name (batch/ci_small)")
    batch.add_argument("--out", type=Path, required=True, metavar="DIR")
    batch.add_argument("--workers", type=int, default=None, help="parallel workers (default: CPU count)")
    batch.add_argument("--executor", choices=("process", "dask"), default="process")
    batch.add_argument("--address", default=None, help="Dask scheduler address (default: a local cluster)")
    batch.add_argument("--retry-errors", action="store_true",
                       help="run again the runs recorded as error or timeout_wall (e.g. after a full disk)")  # fmt: skip
    _tune_parser(verbs)

    cache = verbs.add_parser("cache", help="list or clear the compiled numba kernels cached on disk")
    cache.add_argument("action", nargs="?", choices=("info", "clear"), default="info",
                       help="info (default): where the cache files are and how many; clear: remove "
                            "them (after editing a kernel hook)")  # fmt: skip
    return parser


def _tune_parser(verbs: argparse._SubParsersAction) -> None:
    tune = verbs.add_parser("tune", help="optimise gains and guidance over seeds (Optuna); evaluate held-out")
    tune.add_argument("tune_file", type=Path)
    tune.add_argument("--out", type=Path, required=True)
    tune.add_argument("--trials", type=int, default=None, help="finished trials the study should hold "
                      "(default: the spec's budget.trials; a rerun with more grows the study)")
    tune.add_argument("--workers", type=int, default=1, help="optimising processes (or Dask workers)")
    tune.add_argument("--storage", default=None, help="an Optuna RDB URL (default: sqlite:///OUT/study.db)")
    tune.add_argument("--executor", choices=("process", "dask"), default="process")
    tune.add_argument("--address", default=None, help="Dask scheduler address (default: a local cluster)")
    tune.add_argument("--no-heldout", action="store_true", help="skip the held-out evaluation")


def _load(args: argparse.Namespace, plan: bool = True):
    from mm_mujoco.api import check_names
    from mm_mujoco.config.load import load_scenario, parse_override

    overrides = [parse_override(text) for text in args.overrides]
    return check_names(load_scenario(args.config, seed=args.seed, overrides=overrides, plan=plan))


def _default_out(args: argparse.Namespace, suffix: str) -> Path:
    stem = Path(args.config).stem if args.config else "paper_3mm"
    return Path("runs") / f"{stem}-{suffix}"


def _video_options(args: argparse.Namespace) -> VideoOptions:
    """The one VideoOptions of the command, every option checked now (before anything is written)."""
    from mm_mujoco.render.options import video_options

    return video_options(
        layout=args.layout, camera=None if args.camera is None else tuple(args.camera), size=args.size,
        fps=args.fps, speed=args.speed, trail=args.trail, discs=args.discs, workers=args.render_workers,
        force=getattr(args, "force", False),
    )  # fmt: skip


def _cmd_run(args: argparse.Namespace) -> int:
    from mm_mujoco.api import execute

    scenario = _load(args)
    if args.video and args.backend != "mujoco":
        raise _usage("--video: needs --backend mujoco")
    video = _video_options(args) if args.video else None
    suffix = args.backend if args.backend == "ode" else f"mujoco-{args.platform or scenario.mujoco.platform}"
    out = args.out or _default_out(args, suffix)
    frames = None if video is None else Progress("render", 0, "frames")
    with Progress(args.backend, scenario.sim.t_max, "sim s", bound=True) as progress:
        run = execute(scenario, out, backend=args.backend, platform=args.platform, video=video,
                      figures=args.figures, progress=progress, render_progress=frames)  # fmt: skip
        progress.close(run_outcome(run))
    print(
        f"{run.backend}: {run.outcome} — {run.message}; final distance {run.final_distance:.3f} m; "
        f"wall {run.wall_time_s:.2f} s ({wall_split(run)}); results in {out}"
    )
    return EXIT_OK


def wall_split(run) -> str:
    """How a run's wall time divides: the start-up (model, compiled kernels) and the simulation."""
    return f"start-up {run.startup_wall_s:.2f} s: model, numba kernels; simulation {run.simulation_wall_s:.2f} s"


def _cmd_model(args: argparse.Namespace) -> int:
    from mm_mujoco.sim.backend import write_model_xml

    scenario = _load(args, plan=False)  # the model holds no route: validated, never planned
    if args.output.is_dir():
        raise _usage(f"-o {args.output}: is a folder; give a FILE.xml")
    try:
        args.output.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        why = "a parent path is a file" if isinstance(exc, FileExistsError) else exc.strerror
        raise _usage(f"-o {args.output}: cannot create its folder ({why})") from None
    try:
        write_model_xml(scenario, args.output, platform=args.platform)
    except OSError as exc:  # a read-only or full file system, a name too long, no permission
        raise _usage(f"-o {args.output}: cannot write the file ({exc.strerror or exc})") from None
    print(f"wrote {args.output}")
    return EXIT_OK


def _cmd_render(args: argparse.Namespace) -> int:
    from mm_mujoco.render.video import render_run_dir

    options = _video_options(args)
    paths = render_run_dir(args.run_dir, progress=Progress("render", 0, "frames"), options=options)
    print("wrote " + ", ".join(str(p) for p in paths))
    return EXIT_OK


def _cmd_compare(args: argparse.Namespace) -> int:
    from mm_mujoco.fidelity.compare import compare

    scenario = _load(args)
    platforms = platform_names() if args.platform == "both" else (args.platform,)
    out = args.out or _default_out(args, "compare")

    def bar(name: str, t_max: float) -> Progress:
        return Progress(name, t_max, "sim s", bound=True)

    compare(scenario, out, platforms=platforms, run_progress=bar,
            notes=lambda text: print(f"compare: {text}", file=sys.stderr, flush=True))  # fmt: skip
    print(f"wrote {out / 'fidelity.md'} and {out / 'fidelity.json'}")
    return EXIT_OK


def _cmd_configs(args: argparse.Namespace) -> int:
    from mm_mujoco.config.load import bundled_config_dir, bundled_configs

    configs = bundled_configs()
    width = max(map(len, configs)) + 2
    scenarios = {k: v for k, v in configs.items() if not k.startswith("batch/")}
    batches = {k: v for k, v in configs.items() if k.startswith("batch/")}
    print(f"bundled configs (in {bundled_config_dir()}); give the name from any folder")
    for title, group in (("scenarios: mm-mujoco run NAME", scenarios),
                         ("batches: mm-mujoco batch NAME --out DIR", batches)):  # fmt: skip
        print(f"\n{title}")
        for name, description in group.items():
            print(f"  {name:<{width}}{description}")
    return EXIT_OK


def _cmd_batch(args: argparse.Namespace) -> int:
    from mm_mujoco.batch.runner import run_batch

    try:
        result = run_batch(args.batch_file, args.out, workers=args.workers, executor=args.executor,
                           address=args.address, progress=progress_enabled(),
                           retry_errors=args.retry_errors)  # fmt: skip
    except KeyboardInterrupt as exc:
        print("mm-mujoco batch: interrupted; finished runs are kept — rerun the same command to resume",
              file=sys.stderr)  # fmt: skip
        return interrupt_status(exc)
    low, high = result.wilson95
    counts = ", ".join(f"{name} {count}" for name, count in sorted(result.outcomes.items()) if count)
    kept = (f"; {result.kept_failed} error/timeout_wall rows kept from before (--retry-errors reruns them)"
            if result.kept_failed else "")  # fmt: skip
    torn = "; a torn last line of results.jsonl was dropped and its run redone" if result.torn_line_dropped else ""
    print(
        f"batch: {result.total} runs ({result.executed} run now, {result.skipped} resumed); "
        f"reached {result.success_rate:.1%} (95% CI {low:.1%}-{high:.1%}); {counts}{kept}{torn}; "
        f"results in {args.out}"
    )
    return EXIT_OK


# Library errors name the keyword argument (``size: ...``); the command names its flag (``--size``).
_OPTIONS = ("video", "backend", "platform", "camera", "size", "fps", "speed", "workers", "executor",
            "address", "layout", "force")  # fmt: skip
_FLAGS = {name: f"--{name}" for name in _OPTIONS} | {"out_dir": "--out"}
_VIDEO_FLAGS = {"workers": "--render-workers"}  # run and render: workers are the render workers
_KEYWORD = re.compile(r"\b([a-z_]+)=(?:'([^']*)'|(\w+))")  # camera=NAME, layout='split', force=True


def as_flags(message: str, verb: str | None = None) -> str:
    """A library error message in the command's words: the option it names becomes its flag, and
    so do keyword phrases in it (``force=True`` → ``--force``, ``layout='split'`` → ``--layout split``)."""
    flags = _FLAGS | (_VIDEO_FLAGS if verb in ("run", "render") else {})
    name, sep, rest = message.partition(":")
    if not sep:
        return message
    if name in flags:
        name, rest = flags[name], rest.replace("out_dir", "--out")
    return name + sep + _KEYWORD.sub(lambda m: _flag_phrase(m, flags), rest)


def _flag_phrase(match: re.Match[str], flags: dict[str, str]) -> str:
    key, value = match.group(1), match.group(2) if match.group(2) is not None else match.group(3)
    if key not in flags:
        return match.group(0)
    return flags[key] if value == "True" else f"{flags[key]} {value}"


def _cmd_tune(args: argparse.Namespace) -> int:
    from mm_mujoco.tune import run_tune

    try:
        result = run_tune(args.tune_file, args.out, trials=args.trials, workers=args.workers,
                          storage=args.storage, executor=args.executor, address=args.address,
                          heldout=not args.no_heldout)  # fmt: skip
    except KeyboardInterrupt as exc:
        print("mm-mujoco tune: interrupted; finished trials are in the study — rerun the command to resume",
              file=sys.stderr)  # fmt: skip
        return interrupt_status(exc)
    info = result.info
    chosen = info["chosen"]
    best = (f"chosen trial {chosen['number']}: arrival rate {chosen['arrival_rate']:.3f}, median time "
            f"{chosen['median_time']:.1f} s" if chosen else "no feasible trial")  # fmt: skip
    held = info["heldout"].get("heldout")
    heldout = (f"; held-out {held['reached']}/{held['runs']} ({held['rate']:.1%}), "
               f"median {held['median_time']} s" if held else "")  # fmt: skip
    print(f"tune: {result.finished} finished trials; {best}{heldout}; results in {args.out}")
    return EXIT_OK


def _cmd_cache(args: argparse.Namespace) -> int:
    from mm_mujoco.cli import numba_cache

    if args.action == "clear":
        print(f"removed\n{numba_cache.describe(numba_cache.clear())}")
    else:
        print(numba_cache.describe(numba_cache.cache_folders()))
    return EXIT_OK


def _cmd_view(args: argparse.Namespace) -> int:
    from mm_mujoco.envs.viewer import view

    if args.duration is not None and not args.duration > 0:
        raise _usage(f"--duration: must be > 0, got {args.duration}")
    if not args.speed > 0:
        raise _usage(f"--speed: must be > 0, got {args.speed}")
    result = view(_load(args), args.platform, duration=args.duration, speed=args.speed)
    by_clock = result.closed_by == "duration"
    closed = f"closed after --duration {args.duration:g} s" if by_clock else "window closed"
    ending = f"{result.outcome} — {result.message}" if result.outcome else "the run had not ended"
    print(f"view: {closed}; {ending}; {result.sim_time:.2f} s simulated in {result.wall_time:.1f} s "
          f"({result.frames} frames)")  # fmt: skip
    return EXIT_OK


class _UsageError(MmError):
    pass


def _usage(message: str) -> _UsageError:
    return _UsageError(message)


_VERBS: dict[str, Callable[[argparse.Namespace], int]] = {
    "run": _cmd_run, "model": _cmd_model, "render": _cmd_render, "compare": _cmd_compare,
    "batch": _cmd_batch, "view": _cmd_view, "configs": _cmd_configs, "tune": _cmd_tune, "cache": _cmd_cache,
}  # fmt: skip


def _interrupted(verb: str, exc: KeyboardInterrupt, start: float) -> int:
    took = time.perf_counter() - start
    print(f"mm-mujoco {verb}: interrupted ({exc or 'Ctrl-C'}) after {took:.1f} s; the output folder is as it was",
          file=sys.stderr)  # fmt: skip
    return interrupt_status(exc)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``mm-mujoco``; returns the exit status (0 ok, 1 internal error, 2 bad input)."""
    args = build_parser().parse_args(argv)
    start = time.perf_counter()
    try:
        with signals_as_exceptions():  # SIGTERM/SIGHUP unwind like Ctrl-C: every clean-up runs
            return _VERBS[args.verb](args)
    except MmError as exc:
        print(f"mm-mujoco {args.verb}: error: {as_flags(str(exc), args.verb)}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt as exc:
        return _interrupted(args.verb, exc, start)
    except Exception as exc:  # noqa: BLE001 — one line for users; --debug shows the traceback
        interrupt = interrupt_behind(exc)  # a signal during a compiled call comes out as SystemError
        if interrupt is not None:
            return _interrupted(args.verb, interrupt, start)
        if args.debug:
            raise
        if isinstance(exc, OSError) and exc.errno in _IO_FAULTS:
            where = f"{exc.filename}: " if exc.filename else ""
            print(f"mm-mujoco {args.verb}: error: {where}{exc.strerror}", file=sys.stderr)
            return EXIT_BAD_INPUT
        print(
            f"mm-mujoco {args.verb}: internal error: {type(exc).__name__}: {exc} (rerun with --debug for the traceback)",
            file=sys.stderr,
        )
        return EXIT_INTERNAL


if __name__ == "__main__":
    sys.exit(main())

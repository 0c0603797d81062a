"""The paper's figures (Figs 2–8) from a :class:`~mm_mujoco.runs.results.Run`, for any n and any backend.

``run_figures(run, out_dir)`` writes ``workspace.png`` (Fig. 2), ``lyapunov.png`` (Fig. 3),
``platform_velocities.png`` (Fig. 4), ``link_rates.png`` (Fig. 5), ``orientations.png`` (Fig. 6),
``platform_controls.png`` (Fig. 7) and ``link_controls.png`` (Fig. 8); a run of the car model
also ``steering.png`` (steering angle φ, gear σ, reversing shaded). The figures read the run in the
paper's layout (:func:`paper_layout`): for the car ω0 is its yaw rate v0 tan φ/ℓ0 and u2 its yaw
acceleration, by differences of the samples.
``draw_workspace`` and ``draw_robot`` are the building blocks other figures (batch, compare) reuse.

Only ``matplotlib.figure.Figure`` + the Agg canvas are used, never pyplot: nothing registers a
global figure or changes the backend, so calls do not leak into each other or into a user's session.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, cast

import matplotlib
import numpy as np
from matplotlib.artist import Artist
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.gridspec import GridSpec
from matplotlib.legend import Legend
from matplotlib.legend_handler import HandlerPatch
from matplotlib.patches import Circle, Ellipse, PathPatch, Polygon, Rectangle
from matplotlib.path import Path as MplPath

from mm_mujoco.errors import RenderError
from mm_mujoco.lbcs.kinematics import body_centres
from mm_mujoco.report.guidance import draw_route, mark_switches, switch_times
from mm_mujoco.report.moving import DISTANCE_FILE, distance_figure, draw_tracks
from mm_mujoco.robot_models import model_of
from mm_mujoco.runs.results import Run
from mm_mujoco.runs.rundir import atomic_file
from mm_mujoco.scenario import Scenario

if TYPE_CHECKING:
    from matplotlib.typing import ColorType, RcKeyType

DPI = 120
OBSTACLE_GID = "obstacle"  # gid of every ellipse and rod patch drawn by draw_workspace
BACKEND_NAMES = {"ode": "ODE", "mujoco": "MuJoCo"}
TRANSIENT_S = 0.5  # [s] the δ-transient window shown full scale beside a clipped main panel
TRANSIENT_RATIO = 4.0  # split a panel when the transient exceeds the later range this many times
SNAPSHOTS = 6  # robot snapshots along the end-effector path in Fig. 2
PATH_POINTS = 4000  # at most this many samples drawn per path in Fig. 2
# rcParams applied (via rc_context, never globally) while these figures are built and saved
STYLE: dict[RcKeyType, Any] = {
    "font.size": 9,
    "axes.titlesize": 10,
    "legend.fontsize": 8,
    "axes.grid": True,
    "grid.alpha": 0.3,
}

_SUBSCRIPTS = str.maketrans("0123456789", "₀₁₂₃₄₅₆₇₈₉")

STEERING_STATES = {"phi", "gear"}  # a model with these states gets the steering figure
STEERING_FILE = "steering.png"
FIGURE_FILES = (
    "workspace.png",
    "lyapunov.png",
    "platform_velocities.png",
    "link_rates.png",
    "orientations.png",
    "platform_controls.png",
    "link_controls.png",
)


# ---------------------------------------------------------------------------------------------
# building blocks reused by other modules' figures
# ---------------------------------------------------------------------------------------------


def draw_workspace(ax: Axes, scenario: Scenario, *, target: bool = True) -> list[Artist]:
    """Draw the workspace rectangle [0, η1] × [0, η2], the obstacles and the target disc.

    Ellipses are rotated by ψ with semi-axes (A, B) (paper Sec. III-B, Table II); rods are the
    segments from start to end. Every obstacle is one patch with gid ``OBSTACLE_GID``, so
    q + z obstacles give q + z such patches. Sets equal aspect and the axes extent to the workspace.

    Returns:
        The artists added, walls first.
    """
    eta1, eta2 = (float(v) for v in scenario.workspace)
    artists: list[Artist] = [
        ax.add_patch(Rectangle((0, 0), eta1, eta2, fill=False, lw=2.0, ec="0.15", zorder=1))
    ]
    for i, ((cx, cy), (a, b), psi) in enumerate(
        zip(scenario.ellipse_center, scenario.ellipse_axes, scenario.ellipse_angle, strict=True)
    ):
        artists.append(
            ax.add_patch(
                Ellipse(
                    (cx, cy),
                    2 * a,
                    2 * b,
                    angle=math.degrees(psi),
                    fc="0.72",
                    ec="0.35",
                    lw=0.6,
                    gid=OBSTACLE_GID,
                    zorder=2,
                    label="ellipse obstacle" if i == 0 else None,
                )
            )
        )
    for i, (start, end) in enumerate(zip(scenario.rod_start, scenario.rod_end, strict=True)):
        path = MplPath(np.array([start, end]), [MplPath.MOVETO, MplPath.LINETO])
        artists.append(
            ax.add_patch(
                PathPatch(
                    path,
                    fill=False,
                    ec="saddlebrown",
                    lw=2.2,
                    capstyle="round",
                    gid=OBSTACLE_GID,
                    zorder=2,
                    label="rod obstacle" if i == 0 else None,
                )
            )
        )
    if target:
        artists.append(
            ax.add_patch(
                Circle(
                    tuple(scenario.target_center),
                    scenario.target_radius,
                    fc="limegreen",
                    ec="darkgreen",
                    lw=1.0,
                    alpha=0.8,
                    zorder=3,
                    label="target",
                )
            )
        )
    ax.set_xlim(0.0, eta1)
    ax.set_ylim(0.0, eta2)
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    return artists


def workspace_legend(where: Axes | Figure, *args: Any, **kwargs: Any) -> Legend:
    """``where.legend(*args, **kwargs)`` drawing rods (PathPatch segments) as segments, not boxes."""
    handler = HandlerPatch(patch_func=_segment_legend_patch)
    return where.legend(*args, handler_map={PathPatch: handler}, **kwargs)


def _segment_legend_patch(
    legend: Legend,
    orig_handle: Artist,
    xdescent: float,
    ydescent: float,
    width: float,
    height: float,
    fontsize: float,
) -> PathPatch:
    y = height / 2 - ydescent
    segment = MplPath([(-xdescent, y), (width - xdescent, y)], [MplPath.MOVETO, MplPath.LINETO])
    return PathPatch(segment, fill=False)


def joint_points(scenario: Scenario, state: np.ndarray) -> np.ndarray:
    """(n+1, 2) arm base (mid front axle), joints 2..n and the end-effector [m].

    From the link centres of eqs (3)–(4): joint k−1 = p_k − (ℓk/2) e(φk), the last point is (x, y).
    """
    state = np.asarray(state, dtype=float)
    n = scenario.n
    lengths = scenario.lengths
    centres = body_centres(np.ascontiguousarray(state[: n + 3]), lengths)
    phi = np.cumsum(state[2 : n + 3])[1:]
    back = centres[1:] - 0.5 * lengths[1:, None] * np.column_stack([np.cos(phi), np.sin(phi)])
    return np.vstack([back, state[:2]])


def draw_robot(
    ax: Axes,
    scenario: Scenario,
    state: np.ndarray,
    discs: bool = True,
    *,
    color: ColorType = "tab:blue",
    alpha: float = 1.0,
    zorder: float = 5.0,
    label: str | None = None,
) -> list[Artist]:
    """Draw the nMM at one state: the ℓ0 × b0 platform, the links as segments, the end-effector.

    With ``discs`` also the protective discs (radii r0..rn, Sec. III-B) centred at the body
    reference points p_0..p_n of eqs (3)–(4). ``state`` is the paper's x (or just q, its first n+3).

    Returns:
        The artists added.
    """
    state = np.asarray(state, dtype=float)
    n = scenario.n
    centres = body_centres(np.ascontiguousarray(state[: n + 3]), scenario.lengths)
    theta0 = state[2]
    along = 0.5 * scenario.platform_length * np.array([math.cos(theta0), math.sin(theta0)])
    across = 0.5 * scenario.platform_width * np.array([-math.sin(theta0), math.cos(theta0)])
    corners = centres[0] + np.array([along + across, -along + across, -along - across, along - across])
    artists: list[Artist] = [
        ax.add_patch(
            Polygon(
                corners,
                closed=True,
                fc=color,
                ec="black",
                lw=0.6,
                alpha=0.55 * alpha,
                zorder=zorder,
                label=label,
            )
        )
    ]
    joints = joint_points(scenario, state)
    artists += ax.plot(
        joints[:, 0],
        joints[:, 1],
        "-",
        color=color,
        lw=1.6,
        alpha=alpha,
        zorder=zorder + 0.1,
        marker="o",
        ms=2.2,
        solid_capstyle="round",
    )
    if discs:
        for centre, radius in zip(centres, scenario.radii, strict=True):
            artists.append(
                ax.add_patch(
                    Circle(
                        tuple(centre),
                        radius,
                        fill=False,
                        ec=color,
                        lw=0.6,
                        ls="--",
                        alpha=0.8 * alpha,
                        zorder=zorder - 0.1,
                    )
                )
            )
    return artists


def describe_run(run: Run) -> str:
    """A one-line title fragment: backend and outcome, e.g. "ODE · reached at t = 112.3 s"."""
    backend = BACKEND_NAMES.get(run.backend, run.backend)
    platform = run.platform
    if platform:
        backend = f"{backend} ({platform})"
    text = f"{backend} · {run.outcome} at t = {_seconds(run.t_final)} s"
    if run.outcome != "reached" and np.all(np.isfinite(run.state[-1, :2])):
        text += f", {run.final_distance:.2f} m from the target"
    return text


# ---------------------------------------------------------------------------------------------
# the paper's figures
# ---------------------------------------------------------------------------------------------


def run_figures(run: Run, out_dir: str | Path) -> list[Path]:
    """Write the paper's Figs 2–8 for ``run`` into ``out_dir`` as PNGs (and ``steering.png`` for a
    model that steers); returns the paths written."""
    _check_run(run)
    view = paper_layout(run)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    builders = (
        workspace_figure,
        lyapunov_figure,
        platform_velocities_figure,
        link_rates_figure,
        orientations_figure,
        platform_controls_figure,
        link_controls_figure,
    )
    written = []
    with matplotlib.rc_context(STYLE):
        for name, build in zip(FIGURE_FILES, builders, strict=True):
            written.append(save_figure(build(view), out / name))
        if STEERING_STATES <= set(run.state_names):
            written.append(save_figure(steering_figure(run), out / STEERING_FILE))
        if run.scenario.moving:
            written.append(save_figure(distance_figure(run), out / DISTANCE_FILE))
    return written


def paper_layout(run: Run) -> Run:
    """The run with ``state`` and ``u`` in the paper's layout (x, y, θ0..θn, v0, ω0..ωn), (u1..u_{n+2})
    (the run itself for the paper's model)."""
    model = model_of(run.scenario)
    state = model.paper_view(run.scenario, run.state)
    if state is run.state:
        return run
    return dataclasses.replace(run, state=state, u=model.paper_u(run.scenario, run.t, run.state, run.u))


def steering_figure(run: Run) -> Figure:
    """The car's steering angle φ against its servo authority φ_s and lock φ_max, and its gear σ
    with the reversing intervals (v0 < 0) shaded. One legend for both panels, under
    them: inside, it would sit on the gear line or the ±φ_max dashes, which span the axes."""
    sc = run.scenario
    names = run.state_names
    phi, gear = run.state[:, names.index("phi")], run.state[:, names.index("gear")]
    v0 = run.state[:, names.index("v0")]
    fig = Figure(figsize=(8.0, 6.8))
    grid = _grid(fig, 2, top=0.7, bottom=0.95)
    top = fig.add_subplot(grid[0, 0])
    bottom = fig.add_subplot(grid[1, 0], sharex=top)
    _line(top, run.t, phi, color="tab:blue", label="φ")
    for level, style, label in ((sc.car.steer_limit * sc.phi_max, ":", "±φ_s"), (sc.phi_max, "--", "±φ_max")):
        for sign in (1, -1):
            top.axhline(sign * level, color="0.4", ls=style, lw=0.8, label=label if sign > 0 else None)
    top.set_ylabel("steering angle φ [rad]")
    _line(bottom, run.t, gear, color="tab:green", label="gear σ (+1 forward, −1 reverse)")
    bottom.set_ylim(-1.15, 1.15)
    reversing = v0 < 0
    if np.any(reversing):
        for ax in (top, bottom):
            ax.fill_between(
                run.t,
                0,
                1,
                where=reversing,
                transform=ax.get_xaxis_transform(),
                color="tab:red",
                alpha=0.12,
                lw=0,
                label="reversing (v₀ < 0)",
            )
    bottom.set_ylabel("gear σ")
    bottom.set_xlabel("t [s]")
    share = float(np.mean(reversing)) if reversing.size else 0.0
    fig.suptitle(f"Steering and gear of the car ({share:.0%} of the samples reversing)\n{describe_run(run)}")
    entries = {
        label: handle
        for ax in (top, bottom)
        for handle, label in zip(*ax.get_legend_handles_labels(), strict=True)
    }
    fig.legend(
        list(entries.values()),
        list(entries),
        loc="lower center",
        ncol=len(entries),
        frameon=False,
        bbox_to_anchor=(0.5, 0.01),
    )
    return fig


def save_figure(fig: Figure, path: str | Path) -> Path:
    """Render ``fig`` to a PNG atomically (tmp file, then rename) and release it."""
    path = Path(path)
    FigureCanvasAgg(fig)
    try:
        with atomic_file(path) as tmp:
            fig.savefig(tmp, dpi=DPI, format="png", pil_kwargs={"compress_level": 1})  # speed over bytes
    finally:
        fig.clear()
    return path


def workspace_figure(run: Run, snapshots: int = SNAPSHOTS) -> Figure:
    """Fig. 2: obstacles, target, end-effector and platform-centre paths, robot snapshots."""
    sc = run.scenario
    fig = Figure(figsize=(7.0, 7.6))
    ax = fig.add_subplot(_grid(fig, 1, top=0.65, bottom=1.25)[0, 0])
    draw_workspace(ax, sc)
    draw_route(ax, sc)
    draw_tracks(ax, sc, float(run.t[-1]))
    keep = np.flatnonzero(np.all(np.isfinite(run.state), axis=1))
    keep = keep[_stride_indices(keep.size, PATH_POINTS)]  # a path needs no more points than pixels
    if keep.size:
        states, times = run.state[keep], run.t[keep]
        lengths = sc.lengths
        platform = np.array([body_centres(np.ascontiguousarray(x[: sc.n + 3]), lengths)[0] for x in states])
        ax.plot(*platform.T, "--", color="tab:orange", lw=1.1, zorder=4, label="platform-centre path")
        ax.plot(*states[:, :2].T, "-", color="tab:blue", lw=1.4, zorder=4, label="end-effector path")
        _draw_snapshots(ax, sc, states, times, platform, snapshot_indices(states[:, :2], snapshots))
        ax.plot(*states[0, :2], "s", color="black", ms=6, zorder=9, label="start")
        ax.plot(*states[-1, :2], "*", color="red", ms=11, mec="black", mew=0.5, zorder=9, label="end")
    fig.suptitle(f"Fig. 2 — trajectory of the {sc.n}MM\n{describe_run(run)}")
    workspace_legend(fig, *ax.get_legend_handles_labels(), loc="lower center", ncol=3, frameon=False)
    return fig


def side_by_side_figure(runs: Sequence[Run], titles: Sequence[str]) -> Figure:
    """The same layout run several ways (e.g. faithful and guided), one workspace panel each:
    obstacles, target, the planned route if any, end-effector and platform-centre paths."""
    fig = Figure(figsize=(5.2 * len(runs), 5.9), layout="constrained")
    axes = fig.subplots(1, len(runs), squeeze=False)[0]
    for ax, run, title in zip(axes, runs, titles, strict=True):
        sc = run.scenario
        draw_workspace(ax, sc)
        draw_route(ax, sc)
        keep = _stride_indices(run.t.size, PATH_POINTS)
        states = run.state[keep]
        platform = np.array(
            [body_centres(np.ascontiguousarray(x[: sc.n + 3]), sc.lengths)[0] for x in states]
        )
        ax.plot(*platform.T, "--", color="tab:orange", lw=1.0, zorder=4, label="platform-centre path")
        ax.plot(*states[:, :2].T, "-", color="tab:blue", lw=1.3, zorder=4, label="end-effector path")
        ax.plot(*states[-1, :2], "*", color="red", ms=11, mec="black", mew=0.5, zorder=9, label="end")
        ax.set_title(f"{title}\n{describe_run(run)}", fontsize=9)
    handles = {label: h for ax in axes for h, label in zip(*ax.get_legend_handles_labels(), strict=True)}
    workspace_legend(
        fig, list(handles.values()), list(handles), loc="outside lower center", ncol=4, frameon=False
    )
    return fig


def _draw_snapshots(
    ax: Axes,
    scenario: Scenario,
    states: np.ndarray,
    times: np.ndarray,
    platform: np.ndarray,
    picks: Sequence[int],
) -> None:
    """The robot at the picked samples, coloured early→late, each labelled with its time."""
    cmap = matplotlib.colormaps["viridis"]
    digits = 0 if times[-1] >= 10 else 2
    for j, i in enumerate(picks):
        colour = cmap(0.85 * j / max(len(picks) - 1, 1))
        draw_robot(
            ax,
            scenario,
            states[i],
            color=colour,
            zorder=6,
            label="robot snapshots (protective discs dashed)" if j == 0 else None,
        )
        ax.annotate(
            f"t = {_seconds(times[i], digits)} s",
            platform[i],
            xytext=(0, -14),
            textcoords="offset points",
            ha="center",
            fontsize=7,
            color="0.1",
            zorder=8,
        )


def snapshot_indices(path: np.ndarray, count: int) -> list[int]:
    """Indices of ``count`` samples evenly spread along a path's arc length, first and last included."""
    if path.shape[0] == 0:
        return []
    arc = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(path, axis=0).T))])
    marks = np.linspace(0.0, arc[-1], max(count, 1))
    picks = np.searchsorted(arc, marks).clip(0, path.shape[0] - 1)
    picks[-1] = path.shape[0] - 1
    return sorted(set(int(i) for i in picks))


def _symlog_to_data(ax: Axes, values: np.ndarray) -> None:
    """A symmetric log axis spanning the data (L̇ runs over decades and is ≤ 0 in theory), with
    the linear band at the smallest magnitude reached, so no decade is spent on an empty sign."""
    finite = np.asarray(values, dtype=float)
    finite = finite[np.isfinite(finite)]
    magnitude = np.abs(finite)
    if not np.any(magnitude > 0):
        return
    top = float(magnitude.max())
    smallest = max(float(magnitude[magnitude > 0].min()), top * 1e-6)
    linthresh = 10.0 ** math.floor(math.log10(smallest))  # a decade, so band and ticks line up
    ax.set_yscale("symlog", linthresh=linthresh)
    lo, hi = float(finite.min()), float(finite.max())
    ax.set_ylim(2.0 * lo if lo < 0 else -linthresh, 2.0 * hi if hi > 0 else linthresh)


def _stride_indices(count: int, limit: int) -> np.ndarray:
    """Every k-th of ``count`` indices so that at most ``limit`` remain, the last always kept."""
    if count <= limit:
        return np.arange(count)
    picks = np.arange(0, count, math.ceil(count / limit))
    return picks if picks[-1] == count - 1 else np.append(picks, count - 1)


def lyapunov_figure(run: Run) -> Figure:
    """Fig. 3: L(x(t)) (log axis) and L̇(x(t)) (symmetric log axis; Theorem 1 wants L̇ ≤ 0)."""
    fig = Figure(figsize=(7.5, 5.5))
    top, bottom = cast("np.ndarray", _grid(fig, 2, hgap=0.15).subplots(sharex=True))  # two Axes
    _line(top, run.t, run.L, color="tab:blue", label="L")
    if np.any(np.isfinite(run.L) & (run.L > 0)):
        top.set_yscale("log")
    top.set_ylabel("L [m²]")
    fig.suptitle(f"Fig. 3 — Lyapunov function and its time derivative\n{describe_run(run)}")
    dldt = run.extra_arrays.get("dLdt_obstacles")
    _line(
        bottom, run.t, run.Ldot, color="tab:red", label="dL/dt" if dldt is None else "dL/dt = −Σδν² + ∂L/∂t"
    )
    bottom.axhline(0.0, color="0.3", lw=0.6)
    if dldt is not None:  # moving obstacles: L may rise by ∂L/∂t (docs/moving_obstacles.md)
        _line(bottom, run.t, dldt, color="purple", label="∂L/∂t (moving obstacles)")
    _symlog_to_data(bottom, run.Ldot if dldt is None else np.concatenate([run.Ldot, dldt]))
    bottom.set_ylabel("dL/dt [m²/s]")
    bottom.set_xlabel("t [s]")
    switches = switch_times(run.extra_summary)
    if switches.size:  # a guided run: L is the active leg's, and jumps where a leg starts
        top.set_ylabel("L of the active leg [m²]")
        for ax in (top, bottom):
            mark_switches(ax, switches, label=ax is top)
    for ax in (top, bottom):
        ax.legend(loc="upper right")
    return fig


def platform_velocities_figure(run: Run) -> Figure:
    """Fig. 4: the platform's forward speed v0 and angular rate ω0."""
    n = run.scenario.n
    rows = [(run.state[:, n + 3], ["v₀"], "v₀ [m/s]"), (run.state[:, n + 4], ["ω₀"], "ω₀ [rad/s]")]
    return _series_figure(run, "Fig. 4 — velocities of the wheeled platform", rows)


def link_rates_figure(run: Run) -> Figure:
    """Fig. 5: the link rates ω1..ωn."""
    n = run.scenario.n
    labels = [f"ω{_sub(k)}" for k in range(1, n + 1)]
    rows = [(run.state[:, n + 5 :], labels, "ωₖ [rad/s]")]
    return _series_figure(run, f"Fig. 5 — rotational velocities of the {n} links", rows)


def orientations_figure(run: Run) -> Figure:
    """Fig. 6: the orientations θ0 (platform) and θ1..θn (links, each relative to the previous)."""
    n = run.scenario.n
    labels = ["θ₀ (platform)"] + [f"θ{_sub(k)}" for k in range(1, n + 1)]
    rows = [(run.state[:, 2 : n + 3], labels, "θ [rad]")]
    return _series_figure(run, f"Fig. 6 — orientations of the bodies of the {n}MM", rows)


def platform_controls_figure(run: Run) -> Figure:
    """Fig. 7: the platform's controls u1 = v̇0 and u2 = ω̇0 (Theorem 1)."""
    rows = [(run.u[:, 0], ["u₁"], "u₁ [m/s²]"), (run.u[:, 1], ["u₂"], "u₂ [rad/s²]")]
    return _series_figure(run, "Fig. 7 — controllers of the wheeled platform", rows)


def link_controls_figure(run: Run) -> Figure:
    """Fig. 8: the link controls u3..u_{n+2} = ω̇1..ω̇n (Theorem 1)."""
    n = run.scenario.n
    labels = [f"u{_sub(k + 2)}" for k in range(1, n + 1)]
    rows = [(run.u[:, 2:], labels, "uₖ [rad/s²]")]
    return _series_figure(run, f"Fig. 8 — controllers of the {n} links", rows)


# ---------------------------------------------------------------------------------------------
# time-series helpers
# ---------------------------------------------------------------------------------------------


def _series_figure(run: Run, title: str, rows: Sequence[tuple[np.ndarray, list[str], str]]) -> Figure:
    """One row of panels per (values (T,) or (T, k), labels, y label), sharing the time axis.

    A row whose first TRANSIENT_S seconds dwarf the rest (the δ = 500 start, Table II) has its main
    panel clipped to the later range; then every row gets a narrow full-scale panel of that window
    on its left, so the early spike and the later behaviour both stay readable and the axes align.
    """
    t = run.t
    series = [np.asarray(v, dtype=float).reshape(t.size, -1) for v, _, _ in rows]
    clipped = [_transient_dominates(t, v) for v in series]
    split = any(clipped)
    fig = Figure(figsize=(8.0, 1.2 + 2.8 * len(rows)))
    grid = _grid(
        fig, len(rows), [1, 4] if split else [1], top=0.85 if split else 0.7, hgap=0.7 if split else 0.55
    )
    first = None
    for r, (values, (_, labels, ylabel), clip) in enumerate(zip(series, rows, clipped, strict=True)):
        main = fig.add_subplot(grid[r, -1], sharex=first)
        first = first or main
        _series_panel(main, t, values, labels, ylabel)
        if clip:
            main.set_ylim(*_padded_range(values[t >= t[0] + TRANSIENT_S]))
            main.set_title(f"whole run, y range of t ≥ {TRANSIENT_S:g} s", fontsize=8)
        if split:
            zoom = fig.add_subplot(grid[r, 0])
            early = t <= t[0] + TRANSIENT_S
            _series_panel(zoom, t[early], values[early], None, ylabel)
            zoom.set_xlim(t[0], t[0] + TRANSIENT_S)
            zoom.set_title(f"first {TRANSIENT_S:g} s", fontsize=8)
            if r == len(rows) - 1:
                zoom.set_xlabel("t [s]")
        if r == len(rows) - 1:
            main.set_xlabel("t [s]")
    fig.suptitle(f"{title}\n{describe_run(run)}")
    return fig


def _grid(
    fig: Figure,
    rows: int,
    width_ratios: Sequence[float] = (1,),
    *,
    left: float = 0.75,
    right: float = 0.2,
    top: float = 0.7,
    bottom: float = 0.5,
    hgap: float = 0.55,
    wgap: float = 0.8,
) -> GridSpec:
    """A grid with margins and gaps in inches: a fixed layout is ~35 % cheaper to render than
    matplotlib's constrained layout, and these figures' label sizes are known in advance."""
    width, height = fig.get_size_inches()
    cols = len(width_ratios)
    mean_w = (width - left - right - wgap * (cols - 1)) / cols
    mean_h = (height - top - bottom - hgap * (rows - 1)) / rows
    return fig.add_gridspec(
        rows,
        cols,
        width_ratios=list(width_ratios),
        left=left / width,
        right=1 - right / width,
        bottom=bottom / height,
        top=1 - top / height,
        wspace=wgap / mean_w,
        hspace=hgap / mean_h,
    )


def _series_panel(ax: Axes, t: np.ndarray, values: np.ndarray, labels: list[str] | None, ylabel: str) -> None:
    """Columns of ``values`` against t in colours C0, C1, … (a legend when labelled)."""
    for k in range(values.shape[1]):
        _line(ax, t, values[:, k], color=f"C{k}", label=labels[k] if labels else None)
    ax.set_ylabel(ylabel)
    if labels:
        ax.legend(loc="upper right", ncol=min(len(labels), 6))


def _seconds(t: float, digits: int = 1) -> str:
    """A time with ``digits`` decimals, or three significant digits below 1 s (short runs)."""
    return f"{t:.{digits}f}" if abs(t) >= 1 or t == 0 else f"{t:.3g}"


def _sub(k: int) -> str:
    """k in Unicode subscript digits (plain text renders much faster than mathtext)."""
    return str(k).translate(_SUBSCRIPTS)


def _line(ax: Axes, t: np.ndarray, y: np.ndarray, **kwargs: Any) -> None:
    """A line, with markers when there are too few samples for a line to show."""
    if t.size < 3:
        kwargs.setdefault("marker", "o")
    ax.plot(t, y, lw=1.1, **kwargs)


def _finite_abs(values: np.ndarray) -> np.ndarray:
    values = np.abs(np.asarray(values, dtype=float))
    return values[np.isfinite(values)]


def _transient_dominates(t: np.ndarray, values: np.ndarray) -> bool:
    """True when |values| in the first TRANSIENT_S exceeds the later range TRANSIENT_RATIO times."""
    later = t >= t[0] + TRANSIENT_S
    if np.count_nonzero(later) < 10 or np.count_nonzero(~later) == 0:
        return False
    early_max = _finite_abs(values[~later])
    later_max = _finite_abs(values[later])
    if not early_max.size or not later_max.size:
        return False
    return early_max.max() > TRANSIENT_RATIO * max(later_max.max(), 1e-12)


def _padded_range(values: np.ndarray) -> tuple[float, float]:
    finite = np.asarray(values, dtype=float)
    finite = finite[np.isfinite(finite)]
    lo, hi = float(finite.min()), float(finite.max())
    pad = 0.08 * (hi - lo) if hi > lo else max(abs(hi), 1.0) * 0.1
    return lo - pad, hi + pad


def _check_run(run: Run) -> None:
    """The arrays must fit the scenario's n and model; a mismatch is a RenderError naming the array."""
    n, count = run.scenario.n, run.t.size
    if count == 0:
        raise RenderError("run.t: no samples to plot")
    model = model_of(run.scenario)
    expected = {
        "state": (count, model.state_dim(n)),
        "u": (count, len(model.u_names(n))),
        "L": (count,),
        "Ldot": (count,),
    }
    for name, shape in expected.items():
        actual = np.shape(getattr(run, name))
        if actual != shape:
            raise RenderError(
                f"run.{name}: shape {actual} does not fit n = {n} and {count} samples (expected {shape})"
            )

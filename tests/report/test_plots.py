import dataclasses
import math

import matplotlib
import numpy as np
import pytest
from helpers import chain_config
from matplotlib.figure import Figure
from matplotlib.image import imread
from matplotlib.patches import Circle

import mm_mujoco as mm
from mm_mujoco.errors import RenderError
from mm_mujoco.lbcs.kinematics import arm_base, body_centres
from mm_mujoco.ode import backend as ode
from mm_mujoco.report import plots

SUBSCRIPTS = str.maketrans("0123456789", "₀₁₂₃₄₅₆₇₈₉")
TABLE_II = {"random": {"seed": 4, "ellipses": 20, "rods": 20}}


def short_run(raw=None, t_max=4.0):
    """A real ODE run cut short by sim.t_max (a timeout after t_max/output_dt samples)."""
    return ode.simulate(mm.load_scenario(raw, overrides=[("sim.t_max", t_max)]))


@pytest.fixture(scope="module")
def paper_run():
    return short_run()


@pytest.fixture(scope="module")
def paper_figures(paper_run, tmp_path_factory):
    """run_figures on the paper run once: the paths written and rcParams before and after."""
    before = dict(matplotlib.rcParams)
    paths = plots.run_figures(paper_run, tmp_path_factory.mktemp("figures"))
    return paths, before, dict(matplotlib.rcParams)


def assert_figures_written(paths, out):
    assert [p.name for p in paths] == list(plots.FIGURE_FILES)
    for path in paths:
        assert path.parent == out and path.is_file()
        image = imread(path)[..., :3]
        drawn = np.mean(np.any(image < 0.9, axis=-1))  # share of non-white pixels
        assert drawn > 0.02, path.name
    assert not list(out.glob("*.tmp"))


def test_run_figures_writes_every_figure_non_blank(paper_figures):
    paths, _, _ = paper_figures
    assert_figures_written(paths, paths[0].parent)


@pytest.mark.parametrize("n", [1, 5])
def test_run_figures_work_for_other_arm_lengths(n, tmp_path):
    run = short_run(chain_config(n, obstacles=TABLE_II), t_max=2.0)
    assert_figures_written(plots.run_figures(run, tmp_path), tmp_path)


@pytest.mark.parametrize("n", [1, 5])
def test_link_figures_have_one_labelled_line_per_link(n):
    run = short_run(chain_config(n), t_max=1.0)
    rates, controls, angles = (
        [line.get_label() for line in labelled_lines(build(run))]
        for build in (plots.link_rates_figure, plots.link_controls_figure, plots.orientations_figure)
    )
    assert rates == [f"ω{k}".translate(SUBSCRIPTS) for k in range(1, n + 1)]
    assert controls == [f"u{k}".translate(SUBSCRIPTS) for k in range(3, n + 3)]
    assert len(angles) == n + 1


def test_a_run_of_a_few_samples_still_plots(tmp_path):
    run = short_run(t_max=0.04)
    assert run.t.size <= 4
    assert_figures_written(plots.run_figures(run, tmp_path), tmp_path)


def labelled_lines(fig):
    return [line for ax in fig.axes for line in ax.get_lines() if not line.get_label().startswith("_")]


@pytest.mark.parametrize(
    "build, columns",
    [
        (plots.lyapunov_figure, lambda r, n: np.column_stack([r.L, r.Ldot])),
        (plots.platform_velocities_figure, lambda r, n: r.state[:, n + 3 : n + 5]),
        (plots.link_rates_figure, lambda r, n: r.state[:, n + 5 :]),
        (plots.orientations_figure, lambda r, n: r.state[:, 2 : n + 3]),
        (plots.platform_controls_figure, lambda r, n: r.u[:, :2]),
        (plots.link_controls_figure, lambda r, n: r.u[:, 2:]),
    ],
    ids=lambda v: getattr(v, "__name__", ""),
)
def test_time_series_figures_plot_the_runs_signals_against_t(paper_run, build, columns):
    lines = labelled_lines(build(paper_run))
    expected = columns(paper_run, paper_run.scenario.n)
    assert len(lines) == expected.shape[1]
    for k, line in enumerate(lines):
        np.testing.assert_array_equal(line.get_xdata(), paper_run.t)
        np.testing.assert_array_equal(line.get_ydata(), expected[:, k])


def test_workspace_figure_draws_the_end_effector_path(paper_run):
    (path,) = [
        line
        for line in labelled_lines(plots.workspace_figure(paper_run))
        if line.get_label() == "end-effector path"
    ]
    np.testing.assert_array_equal(path.get_xydata(), paper_run.state[:, :2])


def test_workspace_axes_extent_equals_the_workspace():
    raw = {"workspace": {"width": 62.0, "height": 48.0}, "target": {"center": [58.0, 44.0]}}
    scenario = mm.load_scenario(raw)
    ax = Figure().add_subplot()
    plots.draw_workspace(ax, scenario)
    assert ax.get_xlim() == (0.0, 62.0)
    assert ax.get_ylim() == (0.0, 48.0)


def test_workspace_figure_extent_equals_the_workspace(paper_run):
    ax = plots.workspace_figure(paper_run).axes[0]
    assert ax.get_xlim() == (0.0, paper_run.scenario.workspace[0])
    assert ax.get_ylim() == (0.0, paper_run.scenario.workspace[1])


def obstacle_patches(ax):
    return [p for p in ax.patches if p.get_gid() == plots.OBSTACLE_GID]


EXPLICIT = {
    "ellipses": [{"center": [30.0, 30.0], "axes": [2.0, 1.0], "angle": 0.7, "gamma": 1.0}],
    "rods": [
        {"start": [20.0, 10.0], "end": [22.0, 14.0], "sigma": 1.0},
        {"start": [40.0, 20.0], "end": [36.0, 23.0], "sigma": 1.0},
    ],
}


@pytest.mark.parametrize("obstacles", [TABLE_II, EXPLICIT, {}], ids=["table2", "explicit", "none"])
def test_one_obstacle_patch_per_ellipse_and_rod(obstacles):
    scenario = mm.load_scenario({"obstacles": obstacles})
    ax = Figure().add_subplot()
    plots.draw_workspace(ax, scenario)
    q, z = scenario.ellipse_center.shape[0], scenario.rod_start.shape[0]
    assert len(obstacle_patches(ax)) == q + z


def test_ellipse_patches_have_the_avoidance_functions_axes_and_angle():
    scenario = mm.load_scenario({"obstacles": TABLE_II})
    ax = Figure().add_subplot()
    plots.draw_workspace(ax, scenario)
    ellipses = [p for p in obstacle_patches(ax) if not isinstance(p, matplotlib.patches.PathPatch)]
    for patch, o, (a, b), psi in zip(
        ellipses, scenario.ellipse_center, scenario.ellipse_axes, scenario.ellipse_angle, strict=True
    ):
        # the unit circle's (1, 0), (0, 1) map to o + A e(ψ), o + B n(ψ): EO = 0 there
        ends = patch.get_patch_transform().transform([(1.0, 0.0), (0.0, 1.0)])
        np.testing.assert_allclose(ends[0], o + a * np.array([math.cos(psi), math.sin(psi)]), atol=1e-9)
        np.testing.assert_allclose(ends[1], o + b * np.array([-math.sin(psi), math.cos(psi)]), atol=1e-9)


def test_rod_patches_run_from_start_to_end():
    scenario = mm.load_scenario({"obstacles": EXPLICIT})
    ax = Figure().add_subplot()
    plots.draw_workspace(ax, scenario)
    rods = [p for p in obstacle_patches(ax) if isinstance(p, matplotlib.patches.PathPatch)]
    ends = np.array([p.get_path().vertices for p in rods])
    np.testing.assert_allclose(ends[:, 0], scenario.rod_start)
    np.testing.assert_allclose(ends[:, 1], scenario.rod_end)


def test_protective_discs_sit_on_the_body_centres_with_the_protective_radii(paper_run):
    scenario = paper_run.scenario
    state = paper_run.state[-1]
    ax = Figure().add_subplot()
    discs = [a for a in plots.draw_robot(ax, scenario, state) if isinstance(a, Circle)]
    centres = body_centres(np.ascontiguousarray(state[: scenario.n + 3]), scenario.lengths)
    np.testing.assert_allclose([d.center for d in discs], centres)
    np.testing.assert_allclose([d.radius for d in discs], scenario.radii)


def test_draw_robot_without_discs_draws_no_circles(paper_run):
    ax = Figure().add_subplot()
    artists = plots.draw_robot(ax, paper_run.scenario, paper_run.state[0], discs=False)
    assert artists and not any(isinstance(a, Circle) for a in artists)


def test_platform_rectangle_is_l0_by_b0_around_the_platform_centre(paper_run):
    scenario = paper_run.scenario
    state = paper_run.state[-1]
    ax = Figure().add_subplot()
    corners = plots.draw_robot(ax, scenario, state)[0].get_xy()[:4]
    centre = body_centres(np.ascontiguousarray(state[: scenario.n + 3]), scenario.lengths)[0]
    np.testing.assert_allclose(corners.mean(axis=0), centre, atol=1e-12)
    sides = np.hypot(*np.diff(np.vstack([corners, corners[:1]]), axis=0).T)
    np.testing.assert_allclose(sorted(sides), sorted([scenario.platform_width, scenario.platform_length] * 2))


@pytest.mark.parametrize("n", [1, 3, 5])
def test_joint_points_chain_the_links_from_the_arm_base_to_the_end_effector(n):
    scenario = mm.load_scenario(chain_config(n))
    state = scenario.initial_state
    joints = plots.joint_points(scenario, state)
    np.testing.assert_allclose(joints[0], arm_base(state[: n + 3], scenario.lengths), atol=1e-12)
    np.testing.assert_allclose(joints[-1], state[:2])
    np.testing.assert_allclose(np.hypot(*np.diff(joints, axis=0).T), scenario.links)


def test_snapshots_spread_along_the_path_and_include_both_ends():
    path = np.column_stack([np.linspace(0.0, 10.0, 101) ** 2 / 10.0, np.zeros(101)])
    picks = plots.snapshot_indices(path, 6)
    assert picks[0] == 0 and picks[-1] == 100 and len(picks) == 6
    np.testing.assert_allclose(np.diff(path[picks, 0]), 2.0, atol=0.25)  # equal arc length steps


def test_titles_name_the_backend_and_the_outcome(paper_run):
    title = plots.lyapunov_figure(paper_run).get_suptitle()
    assert f"ODE · {paper_run.outcome} at t = {paper_run.t_final:.1f} s" in title


def test_control_transient_is_shown_full_scale_beside_a_clipped_main_panel(paper_run):
    fig = plots.platform_controls_figure(paper_run)
    zoom, main = sorted(
        (ax for ax in fig.axes if ax.get_ylabel().startswith("u₂")), key=lambda ax: ax.get_position().width
    )  # the u2 row: narrow, then wide
    t, u2 = paper_run.t, paper_run.u[:, 1]
    later = u2[t >= plots.TRANSIENT_S]
    lo, hi = main.get_ylim()
    assert lo <= later.min() and later.max() <= hi
    assert abs(u2[0]) > max(abs(lo), abs(hi))  # the δ spike (Table II) is clipped there …
    assert zoom.get_ylim()[0] <= u2.min() and u2.max() <= zoom.get_ylim()[1]  # … not here


def test_lyapunov_axes_are_log_for_L_and_symlog_for_Ldot(paper_run):
    top, bottom = plots.lyapunov_figure(paper_run).axes
    assert top.get_yscale() == "log" and bottom.get_yscale() == "symlog"
    lo, hi = bottom.get_ylim()
    assert lo <= paper_run.Ldot.min() and paper_run.Ldot.max() <= hi


def test_figures_leave_matplotlib_global_state_alone(paper_figures):
    _, rc_before, rc_after = paper_figures
    assert rc_after == rc_before


def test_arrays_that_do_not_fit_n_raise_a_render_error(paper_run, tmp_path):
    bad = dataclasses.replace(paper_run, u=paper_run.u[:, :2])
    with pytest.raises(RenderError, match="run.u"):
        plots.run_figures(bad, tmp_path)


def test_a_run_ending_in_non_finite_samples_still_plots(paper_run, tmp_path):
    state, lyap = paper_run.state.copy(), paper_run.L.copy()
    state[-3:] = np.nan
    lyap[-3:] = np.inf
    diverged = dataclasses.replace(paper_run, outcome="diverged", state=state, L=lyap)
    assert_figures_written(plots.run_figures(diverged, tmp_path), tmp_path)

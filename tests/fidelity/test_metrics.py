"""Path and time-aligned metrics against hand-computed cases and closed forms."""

import math

import numpy as np
import pytest

from mm_mujoco.fidelity import metrics


def _line(t: np.ndarray, speed: float = 1.0) -> np.ndarray:
    return np.stack([speed * t, np.zeros_like(t)], axis=1)


def test_frechet_parallel_segments_is_their_gap():
    p = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]])
    assert metrics.discrete_frechet(p, p + [0.0, 1.0]) == pytest.approx(1.0)


def test_frechet_detour_is_distance_to_apex():
    p = np.array([[0.0, 0.0], [1.0, 0.0]])
    q = np.array([[0.0, 0.0], [0.5, 2.0], [1.0, 0.0]])
    assert metrics.discrete_frechet(p, q) == pytest.approx(math.hypot(0.5, 2.0))


def test_frechet_reversed_path_is_end_to_end_distance():
    p = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]])
    assert metrics.discrete_frechet(p, p[::-1].copy()) == pytest.approx(2.0)


def test_frechet_uneven_sampling_of_one_segment():
    # q's midpoint must be coupled to an end of p, 0.5 away
    p = np.array([[0.0, 0.0], [1.0, 0.0]])
    q = np.array([[0.0, 0.0], [0.25, 0.0], [0.5, 0.0], [0.75, 0.0], [1.0, 0.0]])
    assert metrics.discrete_frechet(p, q) == pytest.approx(0.5)


def test_hausdorff_ignores_order():
    p = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]])
    assert metrics.hausdorff(p, p[::-1].copy()) == 0.0


def test_hausdorff_is_the_larger_directed_distance():
    p = np.array([[0.0, 0.0], [1.0, 0.0]])
    q = np.array([[0.0, 0.0], [0.5, 2.0], [1.0, 0.0]])
    assert metrics.hausdorff(p, q) == pytest.approx(math.hypot(0.5, 2.0))


def test_path_distances_of_a_path_with_itself_are_zero():
    t = np.linspace(0.0, 10.0, 501)
    path = np.stack([t, np.sin(t)], axis=1)
    dist = metrics.path_distances(path, path)
    assert (dist.frechet, dist.hausdorff) == (0.0, 0.0)


def test_path_distances_of_a_perpendicular_offset_give_the_offset():
    t = np.linspace(0.0, 10.0, 2001)
    dist = metrics.path_distances(_line(t), _line(t) + [0.0, 0.3])
    assert dist.frechet == pytest.approx(0.3) and dist.hausdorff == pytest.approx(0.3)


def test_path_distances_ignore_a_time_shift_along_the_same_path():
    t = np.linspace(0.0, 10.0, 501)
    path = np.stack([t, np.sin(t)], axis=1)
    delayed = np.concatenate([np.repeat(path[:1], 50, axis=0), path])  # 50 samples at rest
    dist = metrics.path_distances(path, delayed)
    assert dist.frechet < 1e-12 and dist.hausdorff < 1e-12


def test_path_distances_respect_max_points():
    t = np.linspace(0.0, 10.0, 20001)
    dist = metrics.path_distances(_line(t), _line(t), max_points=100)
    assert dist.spacing == pytest.approx(10.0 / 99)


def test_resample_keeps_both_ends_and_bounds_the_spacing():
    path = np.array([[0.0, 0.0], [3.0, 0.0], [3.0, 4.0]])
    out, _ = metrics.resample_by_arc_length(path, 0.3)
    steps = np.linalg.norm(np.diff(out, axis=0), axis=1)
    np.testing.assert_allclose(out[[0, -1]], path[[0, -1]])
    assert steps.max() <= 0.3 + 1e-12


def test_resample_carries_values_by_arc_length():
    path = _line(np.array([0.0, 1.0, 1.0, 3.0]))  # one zero-length segment
    out, times = metrics.resample_by_arc_length(path, 0.5, values=np.array([0.0, 1.0, 2.0, 3.0]))
    np.testing.assert_allclose(times, np.interp(out[:, 0], [0.0, 1.0, 3.0], [0.0, 1.0, 3.0]))


def test_resample_of_a_point_is_the_point():
    out, _ = metrics.resample_by_arc_length(np.ones((5, 2)), 0.1)
    np.testing.assert_array_equal(out, [[1.0, 1.0]])


def test_aligned_error_of_a_constant_offset_is_the_offset():
    t = np.linspace(0.0, 5.0, 251)
    err = metrics.aligned_error(t, _line(t), t, _line(t) + [0.0, 0.2])
    assert (err.rms, err.max, err.end) == pytest.approx((0.2, 0.2, 0.2))


def test_aligned_error_of_a_time_shift_is_speed_times_shift():
    t = np.arange(0.0, 10.0 + 1e-9, 0.02)
    shift, speed = 0.5, 2.0
    delayed = _line(np.clip(t - shift, 0.0, None), speed)
    err = metrics.aligned_error(t, _line(t, speed), t, delayed)
    assert err.max == pytest.approx(speed * shift) and err.end == pytest.approx(speed * shift)


def test_aligned_error_uses_only_the_overlap():
    t_long = np.linspace(0.0, 10.0, 501)
    t_short = np.linspace(0.0, 4.0, 201)
    err = metrics.aligned_error(t_long, _line(t_long), t_short, _line(t_short))
    assert err.t_overlap == pytest.approx(4.0) and err.max < 1e-12


def test_common_grid_ends_at_the_overlap_end():
    grid = metrics.common_grid(np.array([0.0, 0.02, 0.04, 0.05]), np.arange(0.0, 1.0, 0.02))
    assert grid[-1] == pytest.approx(0.05) and np.diff(grid).max() <= 0.02 + 1e-12


def test_time_fraction_weights_by_time():
    t = np.array([0.0, 1.0, 2.0, 10.0])
    # trapezoid weights 0.5, 1, 4.5, 4 of 10
    assert metrics.time_fraction(t, [False, False, True, True]) == pytest.approx(0.85)


def test_time_rms_of_a_constant_is_its_magnitude():
    t = np.linspace(0.0, 1.0, 11)
    assert metrics.time_rms(t, np.full(11, -3.0)) == pytest.approx(3.0)


@pytest.mark.parametrize(
    ("v0", "omega0", "beyond"),
    [
        (1.0, 0.5, False),  # atan(1.8·0.5/1) = 0.73 rad < 1.22
        (1.0, 2.0, True),  # atan(3.6) = 1.30 rad > 1.22
        (0.0, 0.3, True),  # turning on the spot
        (-1.0, -2.0, True),  # reversing: the magnitude counts
        (0.0, 0.0, False),  # at rest
    ],
)
def test_steering_beyond_matches_the_steering_angle(v0, omega0, beyond):
    got = metrics.steering_beyond(np.array([v0]), np.array([omega0]), 1.8, 1.2217304763960306)
    assert bool(got[0]) is beyond


def test_lag_along_path_measures_a_delay_on_the_same_path():
    t = np.arange(0.0, 10.0 + 1e-9, 0.02)
    delayed = _line(np.clip(t - 0.5, 0.0, None))
    dist, lag = metrics.lag_along_path(t, _line(t), t, delayed)
    assert dist.max() < 1e-12 and np.nanmax(np.abs(lag[t > 0.6] - 0.5)) < 1e-9


def test_lag_is_undefined_at_rest():
    t = np.linspace(0.0, 2.0, 101)
    _, lag = metrics.lag_along_path(t, _line(t), t, np.zeros((101, 2)))
    assert np.all(np.isnan(lag))


def test_projection_on_a_polyline_is_perpendicular_and_interpolates():
    path = np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 2.0]])
    dist, value = metrics.project_on_polyline(
        path, np.array([0.0, 2.0, 4.0]), np.array([[0.5, -0.3], [2.4, 1.5], [3.0, 3.0]])
    )
    np.testing.assert_allclose(dist, [0.3, 0.4, math.hypot(1.0, 1.0)])
    np.testing.assert_allclose(value, [0.5, 3.5, 4.0])


def test_first_entry_time_and_never():
    t = np.linspace(0.0, 4.0, 5)
    pts = _line(t)
    assert metrics.first_entry_time(t, pts, np.array([3.0, 0.0]), 0.5) == 3.0
    assert metrics.first_entry_time(t, pts, np.array([3.0, 9.0]), 0.5) is None


def test_intervals_finds_maximal_runs():
    assert metrics.intervals([0, 1, 1, 0, 1]) == [(1, 3), (4, 5)]

import math

import numpy as np
import pytest
from helpers import central_gradient, chain_config, random_legal_states
from reference import lyapunov as reference_lyapunov

import mm_mujoco as mm
from mm_mujoco.lbcs import potentials


def test_kernel_L_equals_the_independent_reference(cluttered):
    for x in random_legal_states(cluttered, 20):
        value = potentials.lyapunov(cluttered.params, x).value
        assert value == pytest.approx(float(reference_lyapunov(cluttered, x)), rel=1e-11)


def test_gradient_matches_central_differences(cluttered):
    """∂L/∂x against central differences of the long-double reference at random legal states."""
    for x in random_legal_states(cluttered, 30, seed=1):
        grad = potentials.gradient(cluttered.params, x)
        fd = central_gradient(lambda s: reference_lyapunov(cluttered, s), x)
        np.testing.assert_allclose(grad, fd, rtol=1e-5, atol=1e-6 * np.abs(grad).max())


def _one_ellipse(center, axes, angle, gamma=2.0):
    return mm.load_scenario(
        {"obstacles": {"ellipses": [{"center": center, "axes": axes, "angle": angle, "gamma": gamma}]}}
    )


def test_walls_are_distances_minus_radius(paper_scenario):
    x = paper_scenario.initial_state.copy()
    walls = potentials.avoidance(paper_scenario.params, x)["W"]
    from mm_mujoco.lbcs.kinematics import body_centres

    p = body_centres(x[:6], paper_scenario.lengths)
    r = paper_scenario.radii
    np.testing.assert_allclose(walls[:, 0], p[:, 0] - r)
    np.testing.assert_allclose(walls[:, 3], 50.0 - r - p[:, 1])


def test_ellipse_on_its_rotated_major_axis_hand_computed():
    """A body centre 6 m along an ellipse's rotated major axis (A = 3, B = 1, ψ = π/6):
    EO = ½((6/(3 + r))² − 1); a point on the minor axis uses (B + r) (the paper's typo fixed)."""
    sc = _one_ellipse([30.0, 30.0], [3.0, 1.0], math.pi / 6)
    from mm_mujoco.lbcs.kinematics import body_centres

    x = sc.initial_state.copy()
    p0 = body_centres(x[: sc.n + 3], sc.lengths)[0]
    # move the whole robot so the platform centre sits 6 m along the major axis
    shift = np.array([30.0, 30.0]) + 6.0 * np.array([math.cos(math.pi / 6), math.sin(math.pi / 6)]) - p0
    x[:2] += shift
    eo = potentials.avoidance(sc.params, x)["EO"][0, 0]
    r0 = sc.radii[0]
    assert eo == pytest.approx(0.5 * ((6.0 / (3.0 + r0)) ** 2 - 1.0), rel=1e-12)
    x[:2] += -6.0 * np.array([math.cos(math.pi / 6), math.sin(math.pi / 6)]) + 4.0 * np.array(
        [-math.sin(math.pi / 6), math.cos(math.pi / 6)]
    )
    eo = potentials.avoidance(sc.params, x)["EO"][0, 0]
    assert eo == pytest.approx(0.5 * ((4.0 / (1.0 + r0)) ** 2 - 1.0), rel=1e-12)


@pytest.mark.parametrize(
    "offset, expected_sq",
    [((0.0, 3.0), 9.0), ((-5.0, 2.0), 25.0 + 4.0), ((9.0, -1.0), 1.0 + 1.0)],
    ids=["beside", "before-start", "past-end"],
)
def test_rod_uses_the_clipped_closest_point(offset, expected_sq):
    """Rod from (20, 20) to (28, 20): closest point inside the segment, or an end point."""
    sc = mm.load_scenario(
        {"obstacles": {"rods": [{"start": [20.0, 20.0], "end": [28.0, 20.0], "sigma": 0.5}]}}
    )
    from mm_mujoco.lbcs.kinematics import body_centres

    x = sc.initial_state.copy()
    p0 = body_centres(x[: sc.n + 3], sc.lengths)[0]
    x[:2] += np.array([20.0 + offset[0], 20.0 + offset[1]]) - p0
    ro = potentials.avoidance(sc.params, x)["RO"][0, 0]
    assert ro == pytest.approx(0.5 * (expected_sq - sc.radii[0] ** 2), rel=1e-12)


def test_singularity_and_velocity_bounds_hand_computed():
    sc = mm.load_scenario(chain_config(3))
    x = sc.initial_state.copy()
    x[4], x[5] = 0.5, -2.0  # θ2, θ3
    x[3] = 0.3  # θ1
    x[6:] = [2.0, 0.1, 0.2, -0.3, 0.4]
    values = potentials.avoidance(sc.params, x)
    np.testing.assert_allclose(
        values["S"], [0.5, math.pi - 0.5, 2.0, math.pi - 2.0, 0.5 * (math.pi**2 / 4 - 0.09)]
    )
    w0max = 5.0 * math.tan(7 * math.pi / 18) / 1.8
    np.testing.assert_allclose(values["U"], 0.5 * (np.array([25.0, w0max**2, 1, 1, 1]) - x[6:] ** 2))


def test_L_vanishes_at_rest_on_the_target():
    sc = mm.load_scenario(chain_config(3))
    x = sc.initial_state.copy()
    x[:2] = sc.target_center
    x[6:] = 0.0
    lyap = potentials.lyapunov(sc.params, x)
    assert lyap.value == 0.0
    np.testing.assert_array_equal(lyap.grad_q, 0.0)

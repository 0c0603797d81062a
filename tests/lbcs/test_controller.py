import numpy as np
import pytest
from helpers import chain_config, random_legal_states
from reference import lyapunov as reference_lyapunov

import mm_mujoco as mm
from mm_mujoco.lbcs import controller, potentials
from mm_mujoco.lbcs.kinematics import input_matrix


def test_lyapunov_rate_is_minus_sum_delta_nu_squared(cluttered):
    """dL/dt along the closed-loop vector field = −Σ δ_r ν_r² (Theorem 1), by a 4th-order central
    difference of the long-double reference L along ẋ.

    dL/dt = Σ_i ∂L/∂x_i ẋ_i cancels terms up to ~1e12 down to ~1e4 near barriers, so the tolerance
    is 1e-6 of L̇ plus 1e-7 of Σ|∂L/∂x_i ẋ_i| (a wrong G leaves errors of the order of that sum)."""
    n = cluttered.n
    for x in random_legal_states(cluttered, 25, seed=2):
        xdot = controller.closed_loop_rhs(cluttered.params, x)
        terms = np.sum(np.abs(potentials.gradient(cluttered.params, x) * xdot))
        xl = x.astype(np.longdouble)
        h = np.longdouble(min(1e-9, 1e-5 / float(np.abs(xdot).max())))
        step = h * xdot.astype(np.longdouble)

        def along(s, xl=xl, step=step):
            return reference_lyapunov(cluttered, xl + s * step)

        fd = (-along(2) + 8 * along(1) - 8 * along(-1) + along(-2)) / 12
        rate = float(fd / h)
        expected = -np.sum(cluttered.delta * x[n + 3 :] ** 2)
        assert abs(rate - expected) <= 1e-6 * abs(expected) + 1e-7 * terms, (rate, expected, terms)


def test_reported_Ldot_equals_the_identity(cluttered):
    n = cluttered.n
    for x in random_legal_states(cluttered, 10, seed=3):
        out = controller.evaluate(cluttered.params, x)
        assert out.Ldot == pytest.approx(-np.sum(cluttered.delta * x[n + 3 :] ** 2), rel=1e-9)


def test_control_is_minus_delta_nu_plus_G_over_g(cluttered):
    """u = −(δ∘ν + G)/g with G = B(q)ᵀ ∇_q L, assembled here from the parts."""
    n = cluttered.n
    x = random_legal_states(cluttered, 1, seed=4)[0]
    lyap = potentials.lyapunov(cluttered.params, x)
    big_g = input_matrix(x[: n + 3], cluttered.params.lengths).T @ lyap.grad_q
    expected = -(cluttered.delta * x[n + 3 :] + big_g) / lyap.g
    np.testing.assert_allclose(controller.control(cluttered.params, x), expected, rtol=1e-12)


def test_controls_vanish_at_rest_on_the_target():
    sc = mm.load_scenario(chain_config(3))
    x = sc.initial_state.copy()
    x[:2] = sc.target_center
    x[6:] = 0.0
    np.testing.assert_array_equal(controller.control(sc.params, x), 0.0)


def test_jacobian_matches_the_vector_field():
    sc = mm.load_scenario(chain_config(3))
    x = sc.initial_state.copy()
    jac = controller.closed_loop_jacobian(sc.params, x)
    h = 1e-5
    col = (
        controller.closed_loop_rhs(sc.params, x + h * np.eye(x.size)[7])
        - controller.closed_loop_rhs(sc.params, x - h * np.eye(x.size)[7])
    ) / (2 * h)
    np.testing.assert_allclose(jac[:, 7], col, rtol=1e-4, atol=1e-6)


def test_printed_G_would_break_the_identity(cluttered):
    """Guard for the test itself: replacing G by only its ℓm terms (the paper's printed G_{m+2})
    changes L̇ by far more than the tolerance above at typical states."""
    n = cluttered.n
    if n < 2:
        pytest.skip("the printed G differs from the exact one only for n >= 2")
    x = random_legal_states(cluttered, 1, seed=5)[0]
    out = controller.evaluate(cluttered.params, x)
    lyap = potentials.lyapunov(cluttered.params, x)
    b = input_matrix(x[: n + 3], cluttered.params.lengths)
    truncated = b.copy()
    truncated[:2, 1:] = 0.0
    phi = np.cumsum(x[2 : n + 3])
    lengths = cluttered.params.lengths
    truncated[0, 1:] = -lengths * np.sin(phi)
    truncated[1, 1:] = lengths * np.cos(phi)
    big_g = truncated.T @ lyap.grad_q
    nu = x[n + 3 :]
    u = -(cluttered.delta * nu + big_g) / lyap.g
    ldot = lyap.grad_q @ (b @ nu) + np.sum(lyap.g * nu * u)
    terms = np.sum(
        np.abs(potentials.gradient(cluttered.params, x) * controller.closed_loop_rhs(cluttered.params, x))
    )
    assert abs(ldot - out.Ldot) > 1e-6 * abs(out.Ldot) + 1e-7 * terms

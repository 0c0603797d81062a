import math

import numpy as np
import pytest

from mm_mujoco.lbcs.kinematics import (
    arm_base,
    body_centres,
    end_effector_from_base,
    input_matrix,
    protective_radii,
    rear_axle,
)


def _pose(n, seed=0):
    rng = np.random.default_rng(seed)
    lengths = rng.uniform(0.4, 2.0, n + 1)
    q = np.concatenate([rng.uniform(0, 10, 2), rng.uniform(-math.pi, math.pi, n + 1)])
    return q, lengths


@pytest.mark.parametrize("n", [1, 3, 6])
def test_body_centres_match_eqs_3_4_closed_form(n):
    q, lengths = _pose(n)
    phi = np.cumsum(q[2:])
    e = np.stack([np.cos(phi), np.sin(phi)], axis=1)
    p = body_centres(q, lengths)
    for m in range(n + 1):
        expected = q[:2] - 0.5 * lengths[m] * e[m] - (lengths[m + 1 :, None] * e[m + 1 :]).sum(0)
        np.testing.assert_allclose(p[m], expected, atol=1e-12)


@pytest.mark.parametrize("n", [1, 3, 6])
def test_links_join_end_to_end_from_the_front_axle(n):
    q, lengths = _pose(n, seed=1)
    phi = np.cumsum(q[2:])
    p = body_centres(q, lengths)
    base = arm_base(q, lengths)
    np.testing.assert_allclose(
        p[0],
        rear_axle(q, lengths) + 0.5 * lengths[0] * np.array([math.cos(q[2]), math.sin(q[2])]),
        atol=1e-12,
    )
    joint = base
    for k in range(1, n + 1):
        direction = np.array([math.cos(phi[k]), math.sin(phi[k])])
        np.testing.assert_allclose(p[k], joint + 0.5 * lengths[k] * direction, atol=1e-12)
        joint = joint + lengths[k] * direction
    np.testing.assert_allclose(joint, q[:2], atol=1e-12)


@pytest.mark.parametrize("n", [1, 3, 6])
def test_input_matrix_matches_finite_differences_of_rolling_motion(n):
    """B(q)ν equals d/dt of the end-effector when the rear axle rolls at v0 along θ0 (no slip)."""
    q, lengths = _pose(n, seed=2)
    rng = np.random.default_rng(3)
    nu = rng.uniform(-1, 1, n + 2)
    rear = rear_axle(q, lengths)
    h = 1e-6

    def ee_at(s):
        theta = q[2:] + s * nu[1:]
        # the rear axle moves along the heading, integrated exactly over the short step
        heading_mid = q[2] + 0.5 * s * nu[1]
        base = rear + s * nu[0] * np.array([math.cos(heading_mid), math.sin(heading_mid)])
        return end_effector_from_base(base, theta, lengths)

    fd = (ee_at(h) - ee_at(-h)) / (2 * h)
    qdot = input_matrix(q, lengths) @ nu
    np.testing.assert_allclose(qdot[:2], fd, atol=1e-7)
    np.testing.assert_allclose(qdot[2:], nu[1:], atol=0)


def test_protective_radii_follow_section_3b():
    r = protective_radii(np.array([1.8, 0.8, 0.8, 0.8]), 0.8, 0.1, 0.1, 0.2)
    np.testing.assert_allclose(r, [0.5 * math.hypot(2.0, 1.0), 0.4, 0.4, 0.6])

"""Kinematics of the nMM: body reference points (eqs 3–4), protective radii, q̇ = B(q)ν (system 2).

Notation (paper-notes, "State and kinematics"): q = (x, y, θ0..θn), ν = (v0, ω0..ωn),
φk = θ0 + … + θk, e(φ) = (cos φ, sin φ), n(φ) = (−sin φ, cos φ). ``lengths`` is (ℓ0, ℓ1..ℓn).
Pure functions over numpy arrays, compiled with numba so the controller is cheap enough to run at
every physics step.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


def protective_radii(lengths: np.ndarray, width: float, eps1: float, eps2: float, eps3: float) -> np.ndarray:
    """Protective disc radii r0..rn [m] (paper Sec. III-B).

    r0 = ½√((ℓ0+2ε1)² + (b0+2ε2)²), rk = ℓk/2 for k < n, rn = ℓn/2 + ε3.
    """
    lengths = np.asarray(lengths, dtype=float)
    r = lengths / 2.0
    r[0] = 0.5 * math.hypot(lengths[0] + 2 * eps1, width + 2 * eps2)
    r[-1] += eps3
    return r


@njit(cache=True)
def body_centres(q: np.ndarray, lengths: np.ndarray) -> np.ndarray:
    """Body reference points p_m, m = 0..n, as an (n+1, 2) array [m] (eqs 3–4).

    p_m = ee − (ℓm/2) e(φm) − Σ_{k>m} ℓk e(φk): the platform centre (m = 0) and link centres.
    """
    n1 = lengths.shape[0]
    out = np.empty((n1, 2))
    phi = 0.0
    cos_phi = np.empty(n1)
    sin_phi = np.empty(n1)
    for k in range(n1):
        phi += q[2 + k]
        cos_phi[k] = math.cos(phi)
        sin_phi[k] = math.sin(phi)
    tail_x = 0.0
    tail_y = 0.0
    for m in range(n1 - 1, -1, -1):
        out[m, 0] = q[0] - 0.5 * lengths[m] * cos_phi[m] - tail_x
        out[m, 1] = q[1] - 0.5 * lengths[m] * sin_phi[m] - tail_y
        tail_x += lengths[m] * cos_phi[m]
        tail_y += lengths[m] * sin_phi[m]
    return out


@njit(cache=True)
def input_matrix(q: np.ndarray, lengths: np.ndarray) -> np.ndarray:
    """B(q), the (n+3, n+2) matrix of system (2): q̇ = B(q) ν.

    ė = v0 e(φ0) + Σ_{k=0..n} ℓk n(φk) φ̇k with φ̇k = ω0 + … + ωk, and θ̇j = ωj.
    """
    n1 = lengths.shape[0]
    b = np.zeros((n1 + 2, n1 + 1))
    phi = np.empty(n1)
    acc = 0.0
    for k in range(n1):
        acc += q[2 + k]
        phi[k] = acc
    b[0, 0] = math.cos(phi[0])
    b[1, 0] = math.sin(phi[0])
    col_x = 0.0
    col_y = 0.0
    for j in range(n1 - 1, -1, -1):
        col_x -= lengths[j] * math.sin(phi[j])
        col_y += lengths[j] * math.cos(phi[j])
        b[0, 1 + j] = col_x
        b[1, 1 + j] = col_y
        b[2 + j, 1 + j] = 1.0
    return b


def rear_axle(q: np.ndarray, lengths: np.ndarray) -> np.ndarray:
    """Rear-axle midpoint [m]: platform centre − (ℓ0/2) e(θ0)."""
    centre = body_centres(np.asarray(q, dtype=float), lengths)[0]
    return centre - 0.5 * lengths[0] * np.array([math.cos(q[2]), math.sin(q[2])])


def arm_base(q: np.ndarray, lengths: np.ndarray) -> np.ndarray:
    """Mid front axle, where link 1 is mounted [m]: platform centre + (ℓ0/2) e(θ0)."""
    centre = body_centres(np.asarray(q, dtype=float), lengths)[0]
    return centre + 0.5 * lengths[0] * np.array([math.cos(q[2]), math.sin(q[2])])


def end_effector_from_base(base_xy: np.ndarray, theta: np.ndarray, lengths: np.ndarray) -> np.ndarray:
    """End-effector from the rear axle and θ0..θn: rear + Σ_{k=0..n} ℓk e(φk) [m]."""
    phi = np.cumsum(theta)
    return np.asarray(base_xy, dtype=float) + np.array(
        [np.sum(lengths * np.cos(phi)), np.sum(lengths * np.sin(phi))]
    )

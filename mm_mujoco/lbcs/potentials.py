"""Avoidance functions, the Lyapunov function L and its exact gradient (Theorem 1).

Families (paper Sec. III, paper-notes "Avoidance functions"), each must stay > 0:
W walls (eq. for W_{4m+1..4m+4}), EO ellipses (with the (B_l + r_m) typo fixed), RO rods (closest
point, λ clipped to [0, 1]), S singularities, U velocity bounds. L = F(1 + Φ) + ½|ν|² with
F = ½|ee − p|² and Φ = Σα/W + Σγ/EO + Σσ/RO + Σξ/S + Σβ/U. Vectorised over bodies × obstacles by
numba loops; the kernels take the fields of :class:`mm_mujoco.scenario.ControlParams` in order.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from mm_mujoco.lbcs.kinematics import body_centres
from mm_mujoco.scenario import ControlParams

FAMILIES = ("W", "EO", "RO", "S", "U")


class Lyapunov(NamedTuple):
    """L at a state, ∂L/∂q (n+3,), and g (n+2,) with ∂L/∂ν_r = g_r ν_r."""

    value: float
    grad_q: np.ndarray
    g: np.ndarray


@njit(cache=True, inline="always")
def _ellipse(px, py, r, center, axes, rotation):
    """EO_ml = ½(Â + B̂ − 1) for a body of radius r at (px, py), and ∂EO/∂p (paper Sec. III-B-2,
    with (B_l + r_m) for the paper's misprinted (B_l + r_l)). rotation = (cos ψ, sin ψ)."""
    c = rotation[0]
    s = rotation[1]
    dx = px - center[0]
    dy = py - center[1]
    du = dx * c + dy * s
    dv = -dx * s + dy * c
    ia = 1.0 / ((axes[0] + r) * (axes[0] + r))
    ib = 1.0 / ((axes[1] + r) * (axes[1] + r))
    eo = 0.5 * (du * du * ia + dv * dv * ib - 1.0)
    return eo, du * ia * c - dv * ib * s, du * ia * s + dv * ib * c


@njit(cache=True, inline="always")
def _rod(px, py, r, start, end):
    """RO_mk = ½(|p − c|² − r²) with c the closest point of the segment (λ clipped to [0, 1]),
    and its exact gradient p − c (paper-notes: the printed rod terms are garbled)."""
    sx = end[0] - start[0]
    sy = end[1] - start[1]
    lam = ((px - start[0]) * sx + (py - start[1]) * sy) / (sx * sx + sy * sy)
    lam = min(1.0, max(0.0, lam))
    ex = px - (start[0] + lam * sx)
    ey = py - (start[1] + lam * sy)
    return 0.5 * (ex * ex + ey * ey - r * r), ex, ey


@njit(cache=True)
def _body_terms(
    p, radii, workspace, alpha, ell_center, ell_axes, ell_rotation, gamma, rod_start, rod_end, sigma,
):  # fmt: skip
    """Σ_m (Σα/W + Σγ/EO + Σσ/RO) over bodies m = 0..n, and h (n+1, 2): its gradient in each p_m."""
    h = np.zeros(p.shape)
    total = 0.0
    for m in range(p.shape[0]):
        px = p[m, 0]
        py = p[m, 1]
        r = radii[m]
        # walls left, lower, right, upper: W = x − r, y − r, η1 − r − x, η2 − r − y
        walls = (px - r, py - r, workspace[0] - r - px, workspace[1] - r - py)
        signs = (1.0, 1.0, -1.0, -1.0)
        for k in range(4):
            total += alpha[m, k] / walls[k]
            h[m, k % 2] -= signs[k] * alpha[m, k] / (walls[k] * walls[k])
        for l in range(ell_center.shape[0]):
            eo, gx, gy = _ellipse(px, py, r, ell_center[l], ell_axes[l], ell_rotation[l])
            total += gamma[m, l] / eo
            coef = -gamma[m, l] / (eo * eo)
            h[m, 0] += coef * gx
            h[m, 1] += coef * gy
        for k in range(rod_start.shape[0]):
            ro, ex, ey = _rod(px, py, r, rod_start[k], rod_end[k])
            total += sigma[m, k] / ro
            coef = -sigma[m, k] / (ro * ro)
            h[m, 0] += coef * ex
            h[m, 1] += coef * ey
    return total, h


@njit(cache=True)
def _singularity_terms(q, xi):
    """Σ ξ/S (paper Sec. III-C-2: S_{2m−3} = |θm|, S_{2m−2} = π − |θm|, S_{2n−1} = ½(π/2 − θ1)(π/2 + θ1))
    and its explicit gradient in θ0..θn."""
    n1 = q.shape[0] - 2
    n = n1 - 1
    total = 0.0
    grad = np.zeros(n1)
    for m in range(2, n1):
        th = q[2 + m]
        sgn = 1.0 if th > 0 else -1.0
        sa = abs(th)
        sb = math.pi - abs(th)
        xa = xi[2 * m - 4]
        xb = xi[2 * m - 3]
        total += xa / sa + xb / sb
        grad[m] = (-xa / (sa * sa) + xb / (sb * sb)) * sgn
    th1 = q[3]
    s1 = 0.5 * (0.25 * math.pi * math.pi - th1 * th1)
    total += xi[2 * n - 2] / s1
    grad[1] += xi[2 * n - 2] * th1 / (s1 * s1)
    return total, grad


@njit(cache=True)
def _theta_gradient(q, lengths, h):
    """Σ_m h_m · ∂p_m/∂θj for j = 0..n, the chain rule through eqs (3)–(4):
    ∂p_m/∂θj = Σ_{k ≥ max(j, m)} d_mk (sin φk, −cos φk), d_mm = ℓm/2, d_mk = ℓk (k > m)."""
    n1 = lengths.shape[0]
    cos_phi = np.empty(n1)
    sin_phi = np.empty(n1)
    acc = 0.0
    for k in range(n1):
        acc += q[2 + k]
        cos_phi[k] = math.cos(acc)
        sin_phi[k] = math.sin(acc)
    per_k = np.zeros(n1)
    for m in range(n1):
        for k in range(m, n1):
            d = 0.5 * lengths[m] if k == m else lengths[k]
            per_k[k] += d * (h[m, 0] * sin_phi[k] - h[m, 1] * cos_phi[k])
    grad = np.empty(n1)
    suffix = 0.0
    for j in range(n1 - 1, -1, -1):
        suffix += per_k[j]
        grad[j] = suffix
    return grad


@njit(cache=True)
def _lyapunov_kernel(
    state, lengths, radii, target, workspace, alpha, ell_center, ell_axes, ell_rotation, gamma,
    rod_start, rod_end, sigma, xi, beta, nu_max, delta,
):  # fmt: skip
    """L = F(1 + Φ) + ½|ν|², ∂L/∂q and g (Theorem 1; paper-notes "Lyapunov function")."""
    n3 = lengths.shape[0] + 2
    q = state[:n3]
    nu = state[n3:]
    p = body_centres(q, lengths)
    phi_bodies, h = _body_terms(
        p, radii, workspace, alpha, ell_center, ell_axes, ell_rotation, gamma, rod_start, rod_end, sigma
    )
    phi_sing, dphi_dtheta = _singularity_terms(q, xi)
    u_bounds = 0.5 * (nu_max * nu_max - nu * nu)
    phi_sum = phi_bodies + phi_sing + np.sum(beta / u_bounds)
    ex = q[0] - target[0]
    ey = q[1] - target[1]
    f = 0.5 * (ex * ex + ey * ey)
    value = f * (1.0 + phi_sum) + 0.5 * np.sum(nu * nu)
    grad_q = np.empty(n3)
    grad_q[0] = (1.0 + phi_sum) * ex + f * np.sum(h[:, 0])
    grad_q[1] = (1.0 + phi_sum) * ey + f * np.sum(h[:, 1])
    grad_q[2:] = f * (_theta_gradient(q, lengths, h) + dphi_dtheta)
    g = 1.0 + beta * f / (u_bounds * u_bounds)
    return value, grad_q, g


@njit(cache=True)
def _avoidance_kernel(
    state, lengths, radii, workspace, ell_center, ell_axes, ell_rotation, rod_start, rod_end, nu_max,
):  # fmt: skip
    """Every avoidance function's value: W (n+1, 4), EO (n+1, q), RO (n+1, z), S (2n-1,), U (n+2,)."""
    n1 = lengths.shape[0]
    n = n1 - 1
    q = state[: n + 3]
    nu = state[n + 3 :]
    p = body_centres(q, lengths)
    walls = np.empty((n1, 4))
    eo = np.empty((n1, ell_center.shape[0]))
    ro = np.empty((n1, rod_start.shape[0]))
    for m in range(n1):
        px = p[m, 0]
        py = p[m, 1]
        r = radii[m]
        walls[m, 0] = px - r
        walls[m, 1] = py - r
        walls[m, 2] = workspace[0] - r - px
        walls[m, 3] = workspace[1] - r - py
        for l in range(ell_center.shape[0]):
            eo[m, l] = _ellipse(px, py, r, ell_center[l], ell_axes[l], ell_rotation[l])[0]
        for k in range(rod_start.shape[0]):
            ro[m, k] = _rod(px, py, r, rod_start[k], rod_end[k])[0]
    sing = np.empty(2 * n - 1)
    for m in range(2, n1):
        sing[2 * m - 4] = abs(q[2 + m])
        sing[2 * m - 3] = math.pi - abs(q[2 + m])
    sing[2 * n - 2] = 0.5 * (0.5 * math.pi - q[3]) * (0.5 * math.pi + q[3])
    ubound = 0.5 * (nu_max * nu_max - nu * nu)
    return walls, eo, ro, sing, ubound


def lyapunov(params: ControlParams, state: np.ndarray) -> Lyapunov:
    """L(x), ∂L/∂q and g at a state x ∈ R^{2n+5} (Theorem 1, done exactly as in paper-notes)."""
    value, grad_q, g = _lyapunov_kernel(np.asarray(state, dtype=float), *params)
    return Lyapunov(float(value), grad_q, g)


def gradient(params: ControlParams, state: np.ndarray) -> np.ndarray:
    """The full gradient ∂L/∂x ∈ R^{2n+5}: (∂L/∂q, g ∘ ν)."""
    state = np.asarray(state, dtype=float)
    lyap = lyapunov(params, state)
    nu = state[state.shape[0] - lyap.g.shape[0] :]
    return np.concatenate([lyap.grad_q, lyap.g * nu])


def family_minima_kernel_args(params: ControlParams) -> tuple:
    """The subset of ControlParams the avoidance kernel takes, in its order (bind once per run)."""
    return (
        params.lengths, params.radii, params.workspace, params.ell_center, params.ell_axes,
        params.ell_rotation, params.rod_start, params.rod_end, params.nu_max,
    )  # fmt: skip


def avoidance(params: ControlParams, state: np.ndarray) -> dict[str, np.ndarray]:
    """Every avoidance function at a state, by family: W (n+1, 4), EO (n+1, q), RO (n+1, z),
    S (2n−1,) and U (n+2,). The state is in the Lyapunov domain iff all are > 0."""
    values = _avoidance_kernel(np.asarray(state, dtype=float), *family_minima_kernel_args(params))
    return dict(zip(FAMILIES, values, strict=True))


@njit(cache=True)
def _least(values):
    """The minimum of an array, +inf if empty, NaN if any (as ndarray.min)."""
    out = math.inf
    for v in values.flat:
        if math.isnan(v):
            return v
        out = min(out, v)
    return out


@njit(cache=True)
def families_minima(walls, eo, ro, sing, ubound):
    """(5,) minimum of each family's values (+inf for an empty family): :func:`minima_of` compiled,
    for the solver's per-step outcome check."""
    out = np.empty(5)
    out[0], out[1], out[2] = _least(walls), _least(eo), _least(ro)
    out[3], out[4] = _least(sing), _least(ubound)
    return out


@njit(cache=True)
def _state_minima_kernel(
    state, lengths, radii, workspace, ell_center, ell_axes, ell_rotation, rod_start, rod_end, nu_max,
):  # fmt: skip
    walls, eo, ro, sing, ubound = _avoidance_kernel(
        state, lengths, radii, workspace, ell_center, ell_axes, ell_rotation, rod_start, rod_end, nu_max,
    )  # fmt: skip
    return families_minima(walls, eo, ro, sing, ubound)


def state_minima(avoid_args: tuple, state: np.ndarray) -> np.ndarray:
    """(5,) minimum of each avoidance family at a state (+inf for an empty family), from the
    bound :func:`family_minima_kernel_args`."""
    return _state_minima_kernel(state, *avoid_args)


def minima_of(values: tuple[np.ndarray, ...]) -> np.ndarray:
    """(5,) minimum of each family's values (+inf for an empty family)."""
    return np.array([v.min() if v.size else math.inf for v in values])


def family_minima(params: ControlParams, state: np.ndarray) -> np.ndarray:
    """(5,) minimum of each avoidance family W, EO, RO, S, U (+inf for an empty family)."""
    return state_minima(family_minima_kernel_args(params), np.asarray(state, dtype=float))


# ---------------------------------------------------------------- the Lyapunov domain D(L)
def body_name(m: int) -> str:
    """'platform' for m = 0, 'link k' for m = k."""
    return "platform" if m == 0 else f"link {m}"

"""An independent, straightforward numpy implementation of L (paper-notes definitions), generic in
dtype so tests can evaluate it in long double where finite differences cancel."""

from __future__ import annotations

import numpy as np


def body_centres(q, lengths):
    """p_m from the rear axle forward: rear + Σ_{k<m} ℓk e(φk) + (ℓm/2) e(φm), with the rear axle
    recovered from the end-effector: rear = ee − Σ_k ℓk e(φk)."""
    phi = np.cumsum(q[2:])
    e = np.stack([np.cos(phi), np.sin(phi)], axis=1)
    rear = q[:2] - (lengths[:, None] * e).sum(axis=0)
    out = []
    for m in range(lengths.shape[0]):
        p = rear + (lengths[:m, None] * e[:m]).sum(axis=0) + 0.5 * lengths[m] * e[m]
        out.append(p)
    return np.array(out)


def lyapunov(sc, state):
    dt = state.dtype
    n = sc.n
    P = sc.params
    lengths = P.lengths.astype(dt)
    radii = P.radii.astype(dt)
    q, nu = state[: n + 3], state[n + 3 :]
    p = body_centres(q, lengths)
    pi = np.array(np.pi, dtype=dt)
    walls = np.stack(
        [
            p[:, 0] - radii,
            p[:, 1] - radii,
            P.workspace[0] - radii - p[:, 0],
            P.workspace[1] - radii - p[:, 1],
        ],
        axis=1,
    )
    phi = np.sum(P.alpha / walls)
    for l in range(P.ell_center.shape[0]):
        c, s = np.cos(dt.type(sc.ellipse_angle[l])), np.sin(dt.type(sc.ellipse_angle[l]))
        d = p - P.ell_center[l].astype(dt)
        a_hat = (d[:, 0] * c + d[:, 1] * s) ** 2 / (P.ell_axes[l, 0] + radii) ** 2
        b_hat = (-d[:, 0] * s + d[:, 1] * c) ** 2 / (P.ell_axes[l, 1] + radii) ** 2
        phi += np.sum(P.gamma[:, l] / (0.5 * (a_hat + b_hat - 1)))
    for k in range(P.rod_start.shape[0]):
        a = P.rod_start[k].astype(dt)
        seg = P.rod_end[k].astype(dt) - a
        lam = np.clip(((p - a) @ seg) / (seg @ seg), 0, 1)
        closest = a + lam[:, None] * seg
        ro = 0.5 * (np.sum((p - closest) ** 2, axis=1) - radii**2)
        phi += np.sum(P.sigma[:, k] / ro)
    sing = []
    for m in range(2, n + 1):
        sing += [abs(q[2 + m]), pi - abs(q[2 + m])]
    sing.append(0.5 * (pi / 2 - q[3]) * (pi / 2 + q[3]))
    phi += np.sum(P.xi / np.array(sing, dtype=dt))
    ubound = 0.5 * (P.nu_max**2 - nu**2)
    phi += np.sum(P.beta / ubound)
    f = 0.5 * np.sum((q[:2] - P.target) ** 2)
    return f * (1 + phi) + 0.5 * np.sum(nu**2)

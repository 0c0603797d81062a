"""A robot model's closed loop among obstacles that move as known functions of time.

The model's kernels are the same compiled functions as for fixed obstacles; only their obstacle
arrays are replaced by the obstacles' poses at time t (:mod:`mm_mujoco.lbcs.motion`). With
``obstacles.compensation: cancel`` the controller adds the smallest (g-weighted) change of u that
takes ∂L/∂t > 0 out of L̇ (docs/moving_obstacles.md):

    Δu = −ν max(∂L/∂t, 0) / (Σ_r g_r ν_r² + ε),   so  Σ g_r ν_r Δu_r = −max(∂L/∂t, 0) Σgν²/(Σgν² + ε).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from mm_mujoco.lbcs import motion
from mm_mujoco.lbcs.kinematics import body_centres
from mm_mujoco.robot_models.registry import model_of
from mm_mujoco.scenario import Scenario

# [m²/s²] ε of the cancelling term: it acts fully once the g-weighted kinetic energy Σgν² is well
# above this (|ν| ≳ 0.03), and fades to nothing at rest, where u cannot change L̇ at all.
CANCEL_EPS = 1e-3
# The solver's step is limited so that no obstacle moves more than this fraction of the smallest
# protective radius in one step: the error control of a stiff solver sees only the robot's state.
STEP_TRAVEL = 0.25


@njit(cache=True)
def cancel_term(nu, g, dldt, eps):
    """Δu of the cancelling controller (module doc)."""
    d = max(dldt, 0.0)
    if d == 0.0:
        return np.zeros(nu.shape[0])
    return -d * nu / (np.sum(g * nu * nu) + eps)


class MovingLoop:
    """The closed loop of one leg's scenario with its obstacles at time t."""

    def __init__(self, scenario: Scenario, args: tuple | None = None) -> None:
        self.scenario = scenario
        self.model = model_of(scenario)
        self.args = self.model.kernel_args(scenario) if args is None else args
        self.slots = motion.obstacle_slots(self.args, scenario.params)
        self.avoid_args = self.model.avoidance_args(self.args)
        self.avoid_slots = motion.obstacle_slots(self.avoid_args, scenario.params)
        self.nu = self.model.nu_slice(scenario.n)
        self.cancel = scenario.compensation == "cancel"
        self.geometry = scenario.obstacle_geometry
        # the poses are written in place (motion.poses_into) and read through read-only views, of
        # the same type as Scenario's arrays (the same compiled kernels): the kernel arguments are
        # then built once, and posing at a new time allocates nothing
        # the obstacles that do not move are posed once, here; at each time only the others
        rows = motion.moving_rows(scenario.motion)
        buffers, scratch = self._posed_buffers(), self._posed_buffers()
        self._pose_call = (rows, *scenario.motion, *self.geometry, *buffers)
        self._pose = motion.ObstaclePoses(*map(_read_only, buffers))
        self._posed_args = motion.posed_args(self.args, self.slots, self._pose)
        self._posed_avoid = motion.posed_args(self.avoid_args, self.avoid_slots, self._pose)
        self._posed_t = 0.0
        params = scenario.params
        # the crossing check poses into its own scratch arrays: the loop's poses stay those at _posed_t
        self.crossing_args = (
            *scenario.motion,
            *self.geometry,
            rows,
            *scratch,
            params.lengths,
            params.radii,
            params.ell_axes,
        )
        speed = motion.peak_speed(scenario)
        self.max_step = math.inf if speed == 0.0 else STEP_TRAVEL * float(np.min(scenario.radii)) / speed

    def _posed_buffers(self) -> tuple[np.ndarray, ...]:
        """The seven pose arrays (:func:`mm_mujoco.lbcs.motion.pose_buffers`) with every obstacle
        posed at t = 0."""
        buffers = motion.pose_buffers(len(self.geometry[1]), len(self.geometry[2]))
        every = np.arange(len(self.scenario.motion.kind), dtype=np.int64)
        motion.poses_into(0.0, every, *self.scenario.motion, *self.geometry, *buffers)
        return buffers

    def at(self, t: float) -> tuple[motion.ObstaclePoses, tuple]:
        """The obstacles' poses and the kernel arguments at time t. Both are views of one buffer
        that the next call for another time rewrites: copy what must outlive it."""
        if self._posed_t != t:
            motion.poses_into(float(t), *self._pose_call)
            self._posed_t = t
        return self._pose, self._posed_args

    def dldt(self, t: float, x: np.ndarray) -> float:
        """∂L/∂t at (t, x): the obstacles' motion at fixed state."""
        pose, _ = self.at(t)
        return motion.dldt(self.scenario.params, pose, x)

    def _delta_u(self, t: float, x: np.ndarray, g: np.ndarray) -> np.ndarray:
        return cancel_term(x[self.nu], g, self.dldt(t, x), CANCEL_EPS)

    def rhs(self, t: float, x: np.ndarray) -> np.ndarray:
        """ẋ of the closed loop at (t, x)."""
        _, args = self.at(t)
        out = self.model.rhs_kernel(x, *args)
        if self.cancel:
            g = self.model.control_kernel(x, *args)[2]
            out[self.nu] += self._delta_u(t, x, g)
        return out

    def jacobian(self, t: float, x: np.ndarray) -> np.ndarray:
        """∂ẋ/∂x of the fixed-obstacle closed loop at the obstacles' poses at t (the solver's
        Newton matrix; the cancelling term is left out of it)."""
        return self.model.jacobian_kernel(x, *self.at(t)[1])

    def family_minima(self, t: float, x: np.ndarray) -> np.ndarray:
        """(5,) minimum of each avoidance family at (t, x)."""
        self.at(t)
        return self.model.family_minima(self._posed_avoid, x)

    def nearest(self, t: float, x: np.ndarray) -> str:
        """The obstacle closest to zero at (t, x) over every body (EO_ml, RO_mk relative to the
        size of their terms, as :func:`mm_mujoco.outcomes.barrier_scales`) and, if that one is
        fixed, the moving one closest, in words: which, its value, its speed and its closing
        speed (∇_p f · v / |∇_p f|, ∇_p f pointing away from the obstacle: > 0 is closing in)."""
        found = sorted(self._obstacle_values(t, x), key=lambda f: f[0])
        if not found:
            return "no obstacle"
        text = _described(*found[0][1:])
        if not np.any(found[0][4]):
            moving = next((f for f in found if np.any(f[4])), None)
            text += "" if moving is None else f"; nearest moving: {_described(*moving[1:])}"
        return text

    def _obstacle_values(self, t: float, x: np.ndarray) -> list[tuple]:
        """(relative value, label, value, ∇_p value, obstacle velocity, body) of every EO_ml, RO_mk."""
        params = self.scenario.params
        pose, _ = self.at(t)
        p = body_centres(np.array(x[: self.scenario.n + 3]), params.lengths)
        found = []
        for m, r in enumerate(params.radii):
            for l, (c, s) in enumerate(pose.ell_rotation):
                a, b = params.ell_axes[l] + r
                d = p[m] - pose.ell_center[l]
                du, dv = (d[0] * c + d[1] * s) / a, (-d[0] * s + d[1] * c) / b
                value = 0.5 * (du * du + dv * dv - 1.0)
                grad = np.array([du / a * c - dv / b * s, du / a * s + dv / b * c])
                found.append((value, f"ellipse {l}", value, grad, pose.ell_velocity[l], m))
            for k in range(pose.rod_start.shape[0]):
                seg = pose.rod_end[k] - pose.rod_start[k]
                lam = min(1.0, max(0.0, float((p[m] - pose.rod_start[k]) @ seg / (seg @ seg))))
                e = p[m] - (pose.rod_start[k] + lam * seg)
                value = 0.5 * (e @ e - r * r)
                found.append((value / r**2, f"rod {k}", value, e, pose.rod_velocity[k], m))
        return found

    def crossed(self, times: np.ndarray, states: np.ndarray, floors: np.ndarray) -> bool:
        """Whether an obstacle's avoidance function (EO, RO: the barriers that move) is at or below
        its floor at one of the states (columns of ``states``, at ``times``), each against the
        obstacles where they are then."""
        eo, ro = motion.obstacle_minima_kernel(times, states, *self.crossing_args)
        return bool(eo <= floors[1] or ro <= floors[2])

    def signals(self, t: np.ndarray, states: np.ndarray) -> tuple[np.ndarray, ...]:
        """u, L, L̇ (the total, ∂L/∂t included), family minima and ∂L/∂t at each sample."""
        count = states.shape[0]
        u = np.empty((count, self.model.delta(self.args).shape[0]))
        lyap, ldot, dldt = np.empty(count), np.empty(count), np.empty(count)
        minima = np.empty((count, 5))
        for i in range(count):
            ti, x = float(t[i]), states[i]
            _, args = self.at(ti)
            u[i], _, g, lyap[i], ldot[i] = self.model.control_kernel(x, *args)[:5]
            dldt[i] = self.dldt(ti, x)
            if self.cancel:
                du = self._delta_u(ti, x, g)
                u[i] += du
                ldot[i] += float(np.sum(g * x[self.nu] * du))
            ldot[i] += dldt[i]
            minima[i] = self.family_minima(ti, x)
        return u, lyap, ldot, minima, dldt


def _read_only(array: np.ndarray) -> np.ndarray:
    view = array.view()
    view.setflags(write=False)
    return view


def _described(label: str, value: float, grad: np.ndarray, velocity: np.ndarray, body: int) -> str:
    closing = float(grad @ velocity) / max(float(np.hypot(*grad)), 1e-300)
    kind = "EO" if label.startswith("ellipse") else "RO"
    return (
        f"{label} nearest body {body} ({kind} = {value:.3g}), moving at {float(np.hypot(*velocity)):.3g} "
        f"m/s, closing at {closing:.3g} m/s"
    )

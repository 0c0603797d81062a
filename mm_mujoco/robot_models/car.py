"""The car model: the paper's construction with the yaw rate of a car.

State (x, y, θ0..θn, v0, ω1..ωn, φ, σ): the configuration q = (x, y, θ0..θn) and speeds
ν = (v0, ω1..ωn) of the Lyapunov argument, then the steering angle φ and the gear σ ∈ (−1, 1),
which L does not depend on. No ω0: the yaw rate is θ̇0 = κ v0 with κ = tan φ / ℓ0 (the rear
axle rolls without sideslip as in the paper, and here the steered front axle too), so

    q̇ = B_car(q, φ) ν,   B_car = B(q) M(φ),   M(φ)(v0, ω1..ωn) = (v0, κ v0, ω1..ωn),

with B(q) the paper's input matrix (system 2). L is the paper's L (Theorem 1) with ω0 and its
bound U2 removed; with (G_v, G_w, G_1..G_n) = B(q)ᵀ ∇_q L the paper's generalised forces, the
car's are G = B_carᵀ ∇_q L = (G_v + κ G_w, G_1..G_n) and u = −(δ∘ν + G)/g gives
dL/dt = −Σ δ_r ν_r² for *any* trajectory of φ and σ. Those are driven by bounded laws:

* steering servo φ̇ = ω_φ tanh((φ_des − φ)/(τ ω_φ)), φ_des = −σ φ_s tanh(k G_w / N), which turns
  the car so that κ G_w reinforces the drive (|φ_des| ≤ φ_s < φ_max);
* gear, a Schmitt trigger σ̇ = (tanh(k_s (σ − b / b_h)) − σ) / τ_s, b = G_v / N: forward or
  reverse, flipping only when the translation term clearly says so;

N = |G_v| + |G_w| + ε |ee − p|: the floor ε, scaled to the attraction term, keeps φ_des and b
continuous where G_v and G_w both vanish (a stall point), so such runs come to rest and end as
``stalled`` rather than dither. The steering lock |φ| < φ_max is an S-family avoidance function
S_φ = ½(φ_max − φ)(φ_max + φ), checked but never binding since φ_s < φ_max.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import NamedTuple, cast

import numpy as np
from numba import njit

from mm_mujoco.lbcs.kinematics import input_matrix
from mm_mujoco.lbcs.potentials import (
    FAMILIES,
    _avoidance_kernel,
    _lyapunov_kernel,
    families_minima,
    family_minima_kernel_args,
)
from mm_mujoco.robot_models.base import RobotModel
from mm_mujoco.robot_models.loop import register_loop_kernels
from mm_mujoco.robot_models.paper import PaperModel, theta_names
from mm_mujoco.scenario import DELTA_AT, LENGTHS_AT, NU_MAX_AT, ControlParams, Scenario

TARGET_AT = ControlParams._fields.index("target")
_NO_OMEGA0 = ("beta", "nu_max", "delta")  # the per-speed arrays that lose their ω0 entry


class CarParams(NamedTuple):
    """The steering servo and gear constants (from ``robot.car:``). The kernels take them as a
    float array in this order, read through the ``*_AT`` positions below: numba's dispatcher
    types a named tuple in Python (~3 µs a call), an array in C."""

    phi_max: float  # steering lock [rad]
    phi_s: float  # steering authority φ_s < φ_max [rad]
    steer_rate: float  # ω_φ [rad/s]
    steer_tau: float  # τ [s]
    steer_gain: float  # k
    gear_gain: float  # k_s
    gear_hysteresis: float  # b_h
    gear_tau: float  # τ_s [s]
    eps: float  # floor of N, per metre of |ee − p|


PHI_MAX_AT, PHI_S_AT, STEER_RATE_AT, STEER_TAU_AT, STEER_GAIN_AT = range(5)
GEAR_GAIN_AT, GEAR_HYSTERESIS_AT, GEAR_TAU_AT, EPS_AT = range(5, 9)


@njit(cache=True)
def car_input_matrix(q, phi, lengths):
    """B_car(q, φ) = B(q) M(φ), the (n+3, n+1) input matrix of the car: q̇ = B_car ν. The v0
    column gains κ times the paper's ω0 column, which goes."""
    b = input_matrix(q, lengths)
    kappa = math.tan(phi) / lengths[0]
    out = np.empty((b.shape[0], b.shape[1] - 1))
    out[:, 0] = b[:, 0] + kappa * b[:, 1]
    out[:, 1:] = b[:, 2:]
    return out


@njit(cache=True)
def steer_gear_rates(phi, sigma, g_v, g_w, floor, car):
    """(φ̇, σ̇): the steering servo towards φ_des and the gear's Schmitt trigger (module doc)."""
    norm = abs(g_v) + abs(g_w) + floor
    phi_des = -sigma * car[PHI_S_AT] * math.tanh(car[STEER_GAIN_AT] * g_w / norm)
    rate = car[STEER_RATE_AT]
    phi_dot = rate * math.tanh((phi_des - phi) / (car[STEER_TAU_AT] * rate))
    bias = g_v / norm
    flip = math.tanh(car[GEAR_GAIN_AT] * (sigma - bias / car[GEAR_HYSTERESIS_AT]))
    sigma_dot = (flip - sigma) / car[GEAR_TAU_AT]
    return phi_dot, sigma_dot


@njit(cache=True)
def _floor(car, state, target):
    """The floor of N, scaled to the attraction term |ee − p| (module doc)."""
    return car[EPS_AT] * math.hypot(state[0] - target[0], state[1] - target[1]) + 1e-300


@njit(cache=True)
def _car_control_kernel(state, car, *params):
    """u, G, g, L, L̇ of the car at a state (as the paper model's control kernel returns them),
    then the paper's generalised forces G_v, G_w that steer and shift (the rhs reads them)."""
    lengths = params[LENGTHS_AT]
    delta = params[DELTA_AT]
    n3 = lengths.shape[0] + 2
    n_nu = delta.shape[0]
    core = state[: n3 + n_nu]
    value, grad_q, g = _lyapunov_kernel(core, *params)
    b = input_matrix(state[:n3], lengths)
    # B_carᵀ ∇_q L = (G_v + κ G_w, G_1..G_n) from the paper's Bᵀ ∇_q L (loops beat BLAS here)
    big_g = np.empty(n_nu)
    g_w = 0.0
    for j in range(n_nu + 1):
        total = 0.0
        for i in range(n3):
            total += b[i, j] * grad_q[i]
        if j == 1:
            g_w = total
        else:
            big_g[max(0, j - 1)] = total
    g_v = big_g[0]
    big_g[0] = g_v + math.tan(state[n3 + n_nu]) / lengths[0] * g_w
    u = np.empty(n_nu)
    ldot = 0.0
    for r in range(n_nu):  # one pass, no temporaries
        nu = core[n3 + r]
        u[r] = -(delta[r] * nu + big_g[r]) / g[r]
        ldot += big_g[r] * nu + g[r] * nu * u[r]
    return u, big_g, g, value, ldot, g_v, g_w


@njit(cache=True)
def _car_rhs_kernel(state, car, *params):
    """ẋ = (B_car ν, u, φ̇, σ̇) of the closed loop."""
    u, _, _, _, _, g_v, g_w = _car_control_kernel(state, car, *params)
    lengths = params[LENGTHS_AT]
    target = params[TARGET_AT]
    n_nu = u.shape[0]
    n3 = lengths.shape[0] + 2
    b_car = car_input_matrix(state[:n3], state[-2], lengths)
    out = np.empty(state.shape[0])
    for i in range(n3):  # q̇ = B_car ν (a loop: cheaper than BLAS at this size)
        total = 0.0
        for j in range(n_nu):
            total += b_car[i, j] * state[n3 + j]
        out[i] = total
    out[n3 : n3 + n_nu] = u
    phi_dot, sigma_dot = steer_gear_rates(state[-2], state[-1], g_v, g_w, _floor(car, state, target), car)
    out[-2] = phi_dot
    out[-1] = sigma_dot
    return out


@njit(cache=True)
def _car_jacobian_kernel(state, car, *params):
    """Central-difference Jacobian of the car's closed loop (the paper model's, for this kernel:
    one compiled entry point per model)."""
    dim = state.shape[0]
    jac = np.empty((dim, dim))
    probe = state.copy()
    for i in range(dim):
        step = 1e-7 * max(1.0, abs(state[i]))
        probe[i] = state[i] + step
        plus = _car_rhs_kernel(probe, car, *params)
        probe[i] = state[i] - step
        minus = _car_rhs_kernel(probe, car, *params)
        probe[i] = state[i]
        jac[:, i] = (plus - minus) / (2.0 * step)
    return jac


@njit(cache=True)
def _car_avoidance_kernel(
    state,
    phi_max,
    lengths,
    radii,
    workspace,
    ell_center,
    ell_axes,
    ell_rotation,
    rod_start,
    rod_end,
    nu_max,
):
    """The paper's avoidance functions on (q, ν), with the steering lock S_φ appended to S."""
    n_core = lengths.shape[0] + 2 + nu_max.shape[0]
    walls, eo, ro, sing, ubound = _avoidance_kernel(
        state[:n_core],
        lengths,
        radii,
        workspace,
        ell_center,
        ell_axes,
        ell_rotation,
        rod_start,
        rod_end,
        nu_max,
    )
    phi = state[n_core]
    s = np.empty(sing.shape[0] + 1)
    s[:-1] = sing
    s[-1] = 0.5 * (phi_max - phi) * (phi_max + phi)
    return walls, eo, ro, s, ubound


@njit(cache=True)
def _car_minima_kernel(
    state,
    phi_max,
    lengths,
    radii,
    workspace,
    ell_center,
    ell_axes,
    ell_rotation,
    rod_start,
    rod_end,
    nu_max,
):
    """(5,) family minima of :func:`_car_avoidance_kernel` (compiled: checked at every solver step)."""
    walls, eo, ro, s, ubound = _car_avoidance_kernel(
        state,
        phi_max,
        lengths,
        radii,
        workspace,
        ell_center,
        ell_axes,
        ell_rotation,
        rod_start,
        rod_end,
        nu_max,
    )
    return families_minima(walls, eo, ro, s, ubound)


@njit(cache=True)
def _car_held_rhs(state, u, lengths, held, car):
    """(B_car(q, φ) ν, u, φ̇, σ̇) with ν̇ = u held and the steering and gear driven by the held
    G_v, G_w and floor of N (``held``), as the MuJoCo loop holds them over a control period."""
    n_nu = u.shape[0]
    n3 = lengths.shape[0] + 2
    out = np.empty(state.shape[0])
    out[:n3] = car_input_matrix(state[:n3], state[-2], lengths) @ state[n3 : n3 + n_nu]
    out[n3 : n3 + n_nu] = u
    out[-2], out[-1] = steer_gear_rates(state[-2], state[-1], held[0], held[1], held[2], car)
    return out


@njit(cache=True)
def _car_held_rk4(state, u, held, dt, substeps, car, *params):
    """Classical Runge–Kutta over one interval of :func:`_car_held_rhs`."""
    lengths = params[LENGTHS_AT]
    x = state.copy()
    h = dt / substeps
    for _ in range(substeps):
        k1 = _car_held_rhs(x, u, lengths, held, car)
        k2 = _car_held_rhs(x + 0.5 * h * k1, u, lengths, held, car)
        k3 = _car_held_rhs(x + 0.5 * h * k2, u, lengths, held, car)
        k4 = _car_held_rhs(x + h * k3, u, lengths, held, car)
        x = x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return x


def car_params(scenario: Scenario) -> CarParams:
    """The servo and gear constants from ``scenario.car`` and the steering lock."""
    c = scenario.car
    return CarParams(
        phi_max=scenario.phi_max,
        phi_s=c.steer_limit * scenario.phi_max,
        steer_rate=c.steer_rate,
        steer_tau=c.steer_tau,
        steer_gain=c.steer_gain,
        gear_gain=c.gear_gain,
        gear_hysteresis=c.gear_hysteresis,
        gear_tau=c.gear_tau,
        eps=c.eps,
    )


def without_omega0(params: ControlParams) -> ControlParams:
    """ControlParams with the ω0 entry (index 1) removed from β, ν_max and δ (read-only, as
    Scenario makes them: numba compiles faster code for arrays it knows are not written)."""
    return params._replace(**{f: _read_only(np.delete(getattr(params, f), 1)) for f in _NO_OMEGA0})


def _read_only(array: np.ndarray) -> np.ndarray:
    array.setflags(write=False)
    return array


class CarModel(RobotModel):
    """The car: steering angle φ and gear σ as states the Lyapunov argument does not need."""

    name = "car"
    initial_extras = {"phi": 0.0, "gear": 1.0}

    def state_names(self, n: int) -> tuple[str, ...]:
        return ("x", "y", *theta_names(n), "v0", *(f"omega{k}" for k in range(1, n + 1)), "phi", "gear")

    def u_names(self, n: int) -> tuple[str, ...]:
        return ("u1", *(f"u{k + 2}" for k in range(1, n + 1)))

    def omega_labels(self, n: int) -> tuple[str, ...]:
        return tuple(f"ω{k}" for k in range(1, n + 1))

    def nu_bounds(self, scenario: Scenario) -> np.ndarray:
        return np.delete(scenario.nu_max, 1)

    def default_omega(self, paper_omega: list) -> list:
        return list(paper_omega)[1:]

    def initial_state(self, ee, theta, v0: float, omega, extras: Mapping[str, float]) -> np.ndarray:
        return np.concatenate([ee, theta, [v0], omega, [extras["phi"], extras["gear"]]])

    def paper_view(self, scenario: Scenario, states: np.ndarray) -> np.ndarray:
        states = np.atleast_2d(np.asarray(states, dtype=float))
        n3 = scenario.n + 3
        yaw_rate = states[:, n3] * np.tan(states[:, -2]) / scenario.platform_length
        return np.concatenate([states[:, : n3 + 1], yaw_rate[:, None], states[:, n3 + 1 : -2]], axis=1)

    def paper_u(self, scenario: Scenario, t: np.ndarray, states: np.ndarray, u: np.ndarray) -> np.ndarray:
        """u2 is the car's yaw acceleration d/dt (v0 tan φ / ℓ0), by differences of the samples
        (not a control: the car steers through φ)."""
        yaw_rate = self.paper_view(scenario, states)[:, scenario.n + 4]
        yaw_accel = np.gradient(yaw_rate, t) if len(t) > 1 else np.zeros(len(t))
        return np.concatenate([u[:, :1], yaw_accel[:, None], u[:, 1:]], axis=1)

    def kernel_args(self, scenario: Scenario, params: ControlParams | None = None) -> tuple:
        constants = _read_only(np.array(car_params(scenario), dtype=float))
        return (constants, *without_omega0(scenario.params if params is None else params))

    def loop_model(self, args: tuple) -> CarLoop:
        return CarLoop(args[0], np.array([0.0, 0.0, 1.0]))

    rhs_kernel = staticmethod(_car_rhs_kernel)
    jacobian_kernel = staticmethod(_car_jacobian_kernel)
    control_kernel = staticmethod(_car_control_kernel)

    def commanded_platform_speeds(self, scenario: Scenario, args: tuple, state: np.ndarray) -> np.ndarray:
        """v0 → −G_1/δ_1 and the yaw rate the car makes at that speed, v0 tan φ / ℓ0 (never
        beyond the lock: the car steers, it is not commanded a yaw rate)."""
        v0 = -self.control_kernel(state, *args)[1][0] / self.delta(args)[0]
        return np.array([v0, v0 * math.tan(state[-2]) / scenario.platform_length])

    def held_step(self, args: tuple, x: np.ndarray, u: np.ndarray, dt: float, substeps: int) -> np.ndarray:
        """G_v, G_w and the floor of N at the interval's start, held (as :func:`_loop_remember`)."""
        x = np.ascontiguousarray(x, dtype=float)
        g_v, g_w = self.control_kernel(x, *args)[5:]
        held = np.array([g_v, g_w, _floor(args[0], x, args[_ARG_TARGET])])
        return _car_held_rk4(x, u, held, dt, substeps, *args)

    def gradient(self, args: tuple, state: np.ndarray) -> np.ndarray:
        """(∂L/∂q, g∘ν, 0, 0): L does not depend on φ or σ."""
        state = np.asarray(state, dtype=float)
        core = state[:-2]
        _, grad_q, g = _lyapunov_kernel(core, *args[1:])
        return np.concatenate([grad_q, g * core[grad_q.shape[0] :], [0.0, 0.0]])

    def delta(self, args: tuple) -> np.ndarray:
        return args[1 + DELTA_AT]

    def avoidance_args(self, args: tuple) -> tuple:
        return (args[0][PHI_MAX_AT], *family_minima_kernel_args(ControlParams(*args[1:])))

    def family_minima(self, avoid_args: tuple, state: np.ndarray) -> np.ndarray:
        return _car_minima_kernel(state, *avoid_args)

    def avoidance(self, scenario: Scenario, state: np.ndarray) -> dict[str, np.ndarray]:
        args = self.avoidance_args(self.kernel_args(scenario))
        values = _car_avoidance_kernel(np.asarray(state, dtype=float), *args)
        return dict(zip(FAMILIES, values, strict=True))

    def singularity_labels(self, n: int) -> tuple[str, ...]:
        return (
            *PaperModel.singularity_labels(cast(PaperModel, self), n),  # reads nothing of self
            "|φ| must be < φ_max (the steering lock)",
        )

    def stalled(self, scenario: Scenario, args: tuple, state: np.ndarray) -> bool:
        """The paper's rule, and the steering and the gear at rest too (|φ̇|, |σ̇| < speed_tol)."""
        if not super().stalled(scenario, args, state):
            return False
        rates = self.rhs_kernel(state, *args)[-2:]
        return bool(np.max(np.abs(rates)) < scenario.sim.speed_tol)


# ---------------------------------------------------------------- MuJoCo loop hooks (robot_models.loop)
# positions in the car's kernel arguments (the car constants first, then ControlParams)
_ARG_NU_MAX, _ARG_DELTA, _ARG_TARGET = 1 + NU_MAX_AT, 1 + DELTA_AT, 1 + TARGET_AT


class CarLoop(NamedTuple):
    """The car's φ and σ are model states integrated in the loop (the platform tracks them)."""

    car: np.ndarray  # CarParams as floats (the kernel arguments' first)
    held: np.ndarray  # (3,) G_v, G_w and the floor of N at the last controller evaluation


@njit(cache=True)
def _loop_read_speeds(mk, lay, views, state):
    """v0 (rear-axle velocimeter), ω1..ωn (hinges); φ, σ stay the loop's own."""
    n = lay.n
    state[n + 3] = views.sensordata[lay.vel]
    for k in range(n):
        state[n + 4 + k] = views.qvel[lay.arm_dof[k]]


@njit(cache=True)
def _loop_control(mk, state, args):
    u, big_g, _, _, _, g_v, g_w = _car_control_kernel(state, *args)
    return u, big_g, g_v, g_w


@njit(cache=True)
def _loop_bounds(mk, args):
    return args[_ARG_NU_MAX], args[_ARG_DELTA]


@njit(cache=True)
def _loop_gain(mk, state, args):
    """Not read: the cancelling term of moving obstacles is for the paper model only."""
    return np.ones(args[_ARG_DELTA].shape[0])


@njit(cache=True)
def _loop_remember(mk, state, args, g_v, g_w):
    """G_v, G_w and the floor of N at the controller's start state, held for the period."""
    mk.held[0] = g_v
    mk.held[1] = g_w
    mk.held[2] = _floor(mk.car, state, args[_ARG_TARGET])


@njit(cache=True)
def _loop_advance(mk, state, h):
    """One Euler step of the steering servo and the gear (module doc) with the held G."""
    held = mk.held
    phi_dot, sigma_dot = steer_gear_rates(state[-2], state[-1], held[0], held[1], held[2], mk.car)
    state[-2] += h * phi_dot
    state[-1] += h * sigma_dot


@njit(cache=True)
def _loop_avoidance(mk, state, avoid_args):
    return _car_avoidance_kernel(state, *avoid_args)


register_loop_kernels(
    CarLoop,
    read_speeds=_loop_read_speeds,
    control=_loop_control,
    bounds=_loop_bounds,
    gain=_loop_gain,
    remember=_loop_remember,
    advance=_loop_advance,
    avoidance=_loop_avoidance,
)

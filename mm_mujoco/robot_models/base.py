"""The kinematic-model interface: what a backend needs to know about a robot model.

A model owns its state layout (``state_names``), its controls (``u_names``), the compiled kernels
of its closed loop (B(q), G, u and any extra state dynamics), its avoidance functions and its
at-rest rule. Backends bind a model's kernel arguments once per run (``kernel_args``) and call its
kernels as ``kernel(state, *args)``: one compiled entry point per model, since numba cannot
disk-cache a kernel that takes another function as an argument.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable, Mapping
from typing import ClassVar, NamedTuple

import numpy as np

from mm_mujoco.lbcs.controller import ControlOutput
from mm_mujoco.scenario import ControlParams, Scenario


class RobotModel(ABC):
    """A kinematic model of the mobile manipulator inside the Lyapunov construction."""

    name: ClassVar[str]
    #: the backends that run the model (``api.BACKENDS`` names)
    backends: ClassVar[tuple[str, ...]] = ("ode", "mujoco")
    #: extra ``initial:`` keys the model reads, with their defaults
    initial_extras: ClassVar[Mapping[str, float]] = {}

    # ------------------------------------------------------------ layout
    @abstractmethod
    def state_names(self, n: int) -> tuple[str, ...]:
        """Names of the state columns, in order."""

    @abstractmethod
    def u_names(self, n: int) -> tuple[str, ...]:
        """Names of the controls (accelerations of ν), in order."""

    @abstractmethod
    def omega_labels(self, n: int) -> tuple[str, ...]:
        """The angular rates in ν (``initial.omega`` lists them)."""

    def nu_labels(self, n: int) -> tuple[str, ...]:
        """Labels of ν = (v0, ω…), the U avoidance functions' order."""
        return ("v0", *self.omega_labels(n))

    def nu_bounds(self, scenario: Scenario) -> np.ndarray:
        """The bounds of |ν_r| (the U avoidance functions), in ν's order."""
        return scenario.nu_max

    def state_dim(self, n: int) -> int:
        return len(self.state_names(n))

    def nu_slice(self, n: int) -> slice:
        """Where ν sits in the state (q = (x, y, θ0..θn) always comes first)."""
        slices = self.__dict__.setdefault("_nu_slices", {})  # asked at every solver step (at_rest)
        if n not in slices:
            slices[n] = slice(n + 3, n + 3 + len(self.nu_labels(n)))
        return slices[n]

    @abstractmethod
    def default_omega(self, paper_omega: list) -> list:
        """``initial.omega`` when a config does not give it, from the paper's default ω0..ωn."""

    @abstractmethod
    def initial_state(self, ee, theta, v0: float, omega, extras: Mapping[str, float]) -> np.ndarray:
        """The model's initial state from the ``initial:`` pieces (already validated)."""

    @abstractmethod
    def paper_view(self, scenario: Scenario, states: np.ndarray) -> np.ndarray:
        """States (T, dim) as the paper's x = (x, y, θ0..θn, v0, ω0..ωn) (T, 2n+5): the same
        configuration, ω0 the yaw rate. Geometry consumers (figures, video, comparison) read it."""

    def initial_paper_state(self, scenario: Scenario) -> np.ndarray:
        """The initial state as the paper's x (2n+5,) (:meth:`paper_view`): what the MuJoCo
        model's initial positions and velocities are built from."""
        return self.paper_view(scenario, scenario.initial_state[None, :])[0]

    def paper_u(self, scenario: Scenario, t: np.ndarray, states: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Controls (T, |ν|) as the paper's u (T, n+2); a model without ω0 fills u2 with the yaw
        acceleration ω̇0 of its own motion."""
        return np.asarray(u, dtype=float)

    # ------------------------------------------------------------ kernels
    @abstractmethod
    def kernel_args(self, scenario: Scenario, params: ControlParams | None = None) -> tuple:
        """The arguments every kernel takes after the state, bound once per run. ``params``
        replaces ``scenario.params`` (e.g. with an intermediate target)."""

    @abstractmethod
    def loop_model(self, args: tuple) -> NamedTuple:
        """The model's tuple in the compiled MuJoCo loop, from its kernel arguments: its type picks
        the model's loop hooks (:mod:`mm_mujoco.robot_models.loop`)."""

    rhs_kernel: ClassVar[Callable]  # ẋ(state, *args) of the closed loop
    jacobian_kernel: ClassVar[Callable]  # ∂ẋ/∂x(state, *args)
    control_kernel: ClassVar[Callable]  # (u, G, g, L, L̇)(state, *args)

    @abstractmethod
    def avoidance_args(self, args: tuple) -> tuple:
        """The arguments of :meth:`family_minima` from the kernel arguments."""

    @abstractmethod
    def family_minima(self, avoid_args: tuple, state: np.ndarray) -> np.ndarray:
        """(5,) minimum of each avoidance family W, EO, RO, S, U (+inf for an empty family)."""

    @abstractmethod
    def avoidance(self, scenario: Scenario, state: np.ndarray) -> dict[str, np.ndarray]:
        """Every avoidance function at a state, by family (W, EO, RO, S, U)."""

    @abstractmethod
    def singularity_labels(self, n: int) -> tuple[str, ...]:
        """What each S function guards, in order (for domain-violation messages)."""

    @abstractmethod
    def gradient(self, args: tuple, state: np.ndarray) -> np.ndarray:
        """The full gradient ∂L/∂x at a state, in the state's order."""

    def evaluate(self, args: tuple, state: np.ndarray) -> ControlOutput:
        """u, G, g, L and L̇ at a state."""
        u, big_g, g, value, ldot = self.control_kernel(np.asarray(state, dtype=float), *args)[:5]
        return ControlOutput(u, big_g, g, float(value), float(ldot))

    def commanded_platform_speeds(self, scenario: Scenario, args: tuple, state: np.ndarray) -> np.ndarray:
        """(v0, ω0) the controller drives the platform towards at a state: ν̇ = −(δ∘ν + G)/g
        relaxes ν to −G/δ (the paper's model: both; a model without ω0 gives its own yaw rate)."""
        return -self.control_kernel(state, *args)[1][:2] / self.delta(args)[:2]

    @abstractmethod
    def held_step(self, args: tuple, x: np.ndarray, u: np.ndarray, dt: float, substeps: int) -> np.ndarray:
        """The state after ``dt`` of the model's open loop with ν̇ = u held (RK4 in ``substeps``):
        what the environment's ``ode`` backend steps; extra states follow the model's own laws."""

    def rhs(self, args: tuple, state: np.ndarray) -> np.ndarray:
        return self.rhs_kernel(np.asarray(state, dtype=float), *args)

    def jacobian(self, args: tuple, state: np.ndarray) -> np.ndarray:
        return self.jacobian_kernel(np.asarray(state, dtype=float), *args)

    def sample_signals(self, args: tuple, states: np.ndarray) -> tuple[np.ndarray, ...]:
        """u (T, |ν|), L (T,), L̇ (T,) and family minima (T, 5) at each sampled state."""
        count = states.shape[0]
        u = np.empty((count, self.delta(args).shape[0]))
        lyap = np.empty(count)
        ldot = np.empty(count)
        minima = np.empty((count, 5))
        avoid_args = self.avoidance_args(args)
        for i in range(count):
            u[i], _, _, lyap[i], ldot[i] = self.control_kernel(states[i], *args)[:5]
            minima[i] = self.family_minima(avoid_args, states[i])
        return u, lyap, ldot, minima

    # ------------------------------------------------------------ outcomes
    @abstractmethod
    def delta(self, args: tuple) -> np.ndarray:
        """δ of the model's ν (from the kernel arguments)."""

    def at_rest(self, scenario: Scenario, state: np.ndarray) -> bool:
        """Every |ν_r| below ``sim.speed_tol`` (the reached and stalled rules both need it)."""
        nu = state[self.nu_slice(scenario.n)].tolist()  # on floats: asked at every solver step
        return all(
            map(scenario.sim.speed_tol.__gt__, map(abs, nu))
        )  # NaN is not below it, as in max|ν| < tol

    def stalled(self, scenario: Scenario, args: tuple, state: np.ndarray) -> bool:
        """At rest (checked first, by :meth:`at_rest`) outside the target, and the quasi-static
        velocity −G/δ the controller tends to is ≈ 0: every |G_r/δ_r| < ``sim.stall_tol``."""
        big_g = self.control_kernel(state, *args)[1]
        return bool(np.max(np.abs(big_g / self.delta(args))) < scenario.sim.stall_tol)

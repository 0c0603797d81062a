"""The interface of a MuJoCo platform variant: how the arm's base is built, driven and recorded.

A platform object owns its piece of the MJCF (:meth:`Platform.add_chassis`,
:meth:`Platform.add_arm_actuator`, :meth:`Platform.add_running_gear`), its element names and
constants, its actuation kernel, its extra recorded arrays and its summary keys;
:mod:`mm_mujoco.sim.platforms` holds the registry.

Robot models. A platform runs each ``robot.model`` in :attr:`Platform.robot_variants` (a registry
by model name): :meth:`Platform.loop_model` wraps :meth:`Platform.kernel_model` into that model's
tuple, whose own type selects kernels written for the model's state and u (the paper's
x = (…, v0, ω0, ω1..ωn), u = (v̇0, ω̇0, …); the car's without ω0, with φ, σ last).

Kernels. The control loop (:mod:`mm_mujoco.sim.kernel`) is one numba function for every
platform; it calls the hooks below, which numba resolves at compile time by the type of the
platform's model tuple (its ``Model`` NamedTuple class). Each platform thus gets one compiled,
disk-cached specialisation of the loop, and no function is passed as an argument. A platform
registers its hooks with :func:`register_kernels`:

* ``heading(pm, views, prev)`` → θ0 from mjData, unwrapped against ``prev``;
* ``control_start(pm, ps, start)``: the speeds the controller starts from (in ``start``);
* ``reference(pm, ps, u)``: advance the platform's reference model by u (once per step);
* ``actuate(pm, ps, m_addr, d_addr, lay, views, state, u, sat)``: write ``ctrl`` for u, flag
  saturated actuators in ``sat``;
* ``record(pm, ps, prec, i)``: write the platform's extra arrays of sample i.

``pm`` is the platform's read-only model (addresses, constants), ``ps`` its changing state
(arrays), ``prec`` its recording (arrays with one row per sample). Numba checks a cached loop
against its own file only: after editing a platform kernel, run ``mm-mujoco cache clear``.
"""

from __future__ import annotations

import abc
from collections.abc import Callable, Mapping
from typing import Any, ClassVar, NamedTuple, Protocol

import numpy as np
from numba import njit

from mm_mujoco.errors import ConfigError
from mm_mujoco.robot_models.kernel_hooks import HookTable
from mm_mujoco.scenario import Scenario
from mm_mujoco.sim import names

_HOOKS = HookTable("kernels", __name__)


class ModelBuilder(Protocol):
    """What a platform reads and extends of the MJCF builder (:mod:`mm_mujoco.sim.mjcf`, which
    imports the platforms: hence a protocol here, not its class)."""

    sc: Scenario
    h: Any  # the builder's heights (wheel, arm) [m]
    init: Any  # the scenario's initial motion (centre velocity, rates, wheel spins)
    root: Any  # the dm_control MJCF root element
    qpos: list[float]  # the keyframe, in joint order
    qvel: list[float]
    ctrl: list[float]

    def tyre(self, body: Any, name: str, pos: np.ndarray) -> None: ...


class FinishedLoop(Protocol):
    """What :meth:`Platform.summary` reads of the finished closed loop (:mod:`mm_mujoco.sim.loop`)."""

    pstate: NamedTuple  # the platform's kernel state


class Platform(abc.ABC):
    """One way of carrying the arm; subclasses fill in the model, the kernels and the records.

    ``model``/``data`` are MuJoCo's ``MjModel``/``MjData``; ``joint``/``chassis`` dm_control MJCF
    elements (neither library is typed).
    """

    name: ClassVar[str]
    description: ClassVar[str]
    extra_arrays: ClassVar[tuple[str, ...]] = ()  # names of the recording's fields, in order
    summary_keys: ClassVar[tuple[str, ...]] = ()  # the keys of :meth:`summary`
    gear_actuators: ClassVar[tuple[str, ...]] = ()  # actuators :meth:`add_running_gear` adds, in order
    #: ``robot.model`` name → (the paper model's kernel tuple, scenario) → that model's tuple
    robot_variants: ClassVar[Mapping[str, Callable[[Any, Scenario], NamedTuple]]] = {}

    def __repr__(self) -> str:
        return f"<platform {self.name}>"

    # ---------------------------------------------------------------- MJCF (see mjcf._Builder)
    @abc.abstractmethod
    def add_chassis(self, builder: ModelBuilder) -> Any:
        """Add the body ``chassis`` with its joints and their initial qpos/qvel; return it."""

    @abc.abstractmethod
    def add_arm_actuator(self, builder: ModelBuilder, k: int, joint: Any) -> None:
        """Add the actuator of arm joint k and its initial ctrl."""

    @abc.abstractmethod
    def add_running_gear(self, builder: ModelBuilder, chassis: Any) -> None:
        """Add wheels, their joints and the platform's actuators (after the arm)."""

    # ---------------------------------------------------------------- control loop
    @abc.abstractmethod
    def kernel_model(self, model: Any, data: Any, scenario: Scenario) -> NamedTuple:
        """The platform's read-only kernel input (addresses by name, constants)."""

    def loop_model(self, model: Any, data: Any, scenario: Scenario) -> NamedTuple:
        """:meth:`kernel_model` for the scenario's robot model (:attr:`robot_variants`)."""
        try:
            variant = self.robot_variants[scenario.model]
        except KeyError:
            message = f"robot.model: {scenario.model!r} does not run on the {self.name} platform"
            raise ConfigError(message) from None
        return variant(self.kernel_model(model, data, scenario), scenario)

    @abc.abstractmethod
    def kernel_state(self, model: Any, scenario: Scenario) -> NamedTuple:
        """The platform's changing state at the scenario's initial state."""

    @abc.abstractmethod
    def allocate_recording(self, capacity: int) -> NamedTuple:
        """Arrays for :attr:`extra_arrays`, one row per sample."""

    @property
    def recording_type(self) -> type:
        """The NamedTuple class of :meth:`allocate_recording` (fields :attr:`extra_arrays`)."""
        return type(self.allocate_recording(0))

    def actuator_names(self, n: int) -> tuple[str, ...]:
        """Actuator names in the compiled model's order: the n arm actuators, then the running gear's."""
        return (*(names.arm_actuator(k) for k in range(1, n + 1)), *self.gear_actuators)

    def set_reference(self, ps: NamedTuple, nu_ref: tuple[float, float]) -> None:  # noqa: B027
        """Override the reference model's platform speeds (v, ω) (tests, calibration); a platform
        without a reference model ignores it."""

    def summary(self, loop: FinishedLoop, steps: int) -> dict[str, Any]:
        """The platform's summary (keys :attr:`summary_keys`) of a finished run."""
        return {}


def register_kernels(model_class: type, **kernels: Callable[..., Any]) -> None:
    """Attach the njit hooks of the platform whose model tuple is ``model_class``."""
    _HOOKS.register(model_class, **kernels)


# The hooks the loop calls; numba picks the platform's kernel by the type of pm (never in Python).
heading = _HOOKS.declare("heading", ("pm", "views", "prev"))
control_start = _HOOKS.declare("control_start", ("pm", "ps", "start"))
reference = _HOOKS.declare("reference", ("pm", "ps", "u"))
actuate = _HOOKS.declare("actuate", ("pm", "ps", "m_addr", "d_addr", "lay", "views", "state", "u", "sat"))
record = _HOOKS.declare("record", ("pm", "ps", "prec", "i"))


@njit(cache=True)
def clip(value, limit):
    """value limited to ±limit."""
    return min(limit, max(-limit, value))


def copy_rows(recording: NamedTuple, count: int) -> dict[str, np.ndarray]:
    """The first ``count`` rows of every field of a recording tuple, copied."""
    return {name: getattr(recording, name)[:count].copy() for name in recording._fields}

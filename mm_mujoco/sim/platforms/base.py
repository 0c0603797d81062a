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
(arrays), ``prec`` its recording (arrays with one row per sample). Numba caches a loop by its
own file only: after editing a platform kernel, delete the ``__pycache__`` ``*.nbi``/``*.nbc``
files of :mod:`mm_mujoco.sim.kernel` (or touch that file).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any, ClassVar, NamedTuple

import numpy as np
from numba import njit
from numba.extending import overload

from mm_mujoco.errors import ConfigError
from mm_mujoco.robot_models.kernel_hooks import HookTable
from mm_mujoco.sim import names

_HOOKS = HookTable("kernels", ("heading", "control_start", "reference", "actuate", "record"))


class Platform:
    """One way of carrying the arm; subclasses fill in the model, the kernels and the records."""

    name: ClassVar[str]
    description: ClassVar[str]
    extra_arrays: ClassVar[tuple[str, ...]] = ()  # names of the recording's fields, in order
    summary_keys: ClassVar[tuple[str, ...]] = ()  # the keys of :meth:`summary`
    gear_actuators: ClassVar[tuple[str, ...]] = ()  # actuators :meth:`add_running_gear` adds, in order
    #: ``robot.model`` name → (the paper model's kernel tuple, scenario) → that model's tuple
    robot_variants: ClassVar[Mapping[str, Callable[[Any, Any], NamedTuple]]] = {}

    def __repr__(self) -> str:
        return f"<platform {self.name}>"

    # ---------------------------------------------------------------- MJCF (see mjcf._Builder)
    def add_chassis(self, builder: Any) -> Any:
        """Add the body ``chassis`` with its joints and their initial qpos/qvel; return it."""
        raise NotImplementedError

    def add_arm_actuator(self, builder: Any, k: int, joint: Any) -> None:
        """Add the actuator of arm joint k and its initial ctrl."""
        raise NotImplementedError

    def add_running_gear(self, builder: Any, chassis: Any) -> None:
        """Add wheels, their joints and the platform's actuators (after the arm)."""
        raise NotImplementedError

    # ---------------------------------------------------------------- control loop
    def kernel_model(self, model: Any, data: Any, scenario: Any) -> NamedTuple:
        """The platform's read-only kernel input (addresses by name, constants)."""
        raise NotImplementedError

    def loop_model(self, model: Any, data: Any, scenario: Any) -> NamedTuple:
        """:meth:`kernel_model` for the scenario's robot model (:attr:`robot_variants`)."""
        try:
            variant = self.robot_variants[scenario.model]
        except KeyError:
            message = f"robot.model: {scenario.model!r} does not run on the {self.name} platform"
            raise ConfigError(message) from None
        return variant(self.kernel_model(model, data, scenario), scenario)

    def kernel_state(self, model: Any, scenario: Any) -> NamedTuple:
        """The platform's changing state at the scenario's initial state."""
        raise NotImplementedError

    def allocate_recording(self, capacity: int) -> NamedTuple:
        """Arrays for :attr:`extra_arrays`, one row per sample."""
        raise NotImplementedError

    @property
    def recording_type(self) -> type:
        """The NamedTuple class of :meth:`allocate_recording` (fields :attr:`extra_arrays`)."""
        return type(self.allocate_recording(0))

    def actuator_names(self, n: int) -> tuple[str, ...]:
        """Actuator names in the compiled model's order: the n arm actuators, then the running gear's."""
        return (*(names.arm_actuator(k) for k in range(1, n + 1)), *self.gear_actuators)

    def set_reference(self, ps: NamedTuple, nu_ref: tuple[float, float]) -> None:
        """Override the reference model's platform speeds (v, ω) (tests, calibration)."""

    def summary(self, loop: Any, steps: int) -> dict[str, Any]:
        """The platform's summary (keys :attr:`summary_keys`) of a finished run."""
        return {}


def register_kernels(model_class: type, **kernels: Callable[..., Any]) -> None:
    """Attach the njit hooks of the platform whose model tuple is ``model_class``."""
    _HOOKS.register(model_class, **kernels)


_kernel = _HOOKS.resolve


# Stubs the loop calls; numba picks the platform's kernel by the type of pm (never in Python).
def heading(pm, views, prev):  # type: ignore[no-untyped-def]
    raise NotImplementedError("a numba kernel hook")


def control_start(pm, ps, start):  # type: ignore[no-untyped-def]
    raise NotImplementedError("a numba kernel hook")


def reference(pm, ps, u):  # type: ignore[no-untyped-def]
    raise NotImplementedError("a numba kernel hook")


def actuate(pm, ps, m_addr, d_addr, lay, views, state, u, sat):  # type: ignore[no-untyped-def]
    raise NotImplementedError("a numba kernel hook")


def record(pm, ps, prec, i):  # type: ignore[no-untyped-def]
    raise NotImplementedError("a numba kernel hook")


@overload(heading, inline="always")
def _heading(pm, views, prev):  # type: ignore[no-untyped-def]
    fn = _kernel(pm, "heading")
    return lambda pm, views, prev: fn(pm, views, prev)


@overload(control_start, inline="always")
def _control_start(pm, ps, start):  # type: ignore[no-untyped-def]
    fn = _kernel(pm, "control_start")
    return lambda pm, ps, start: fn(pm, ps, start)


@overload(reference, inline="always")
def _reference(pm, ps, u):  # type: ignore[no-untyped-def]
    fn = _kernel(pm, "reference")
    return lambda pm, ps, u: fn(pm, ps, u)


@overload(actuate, inline="always")
def _actuate(pm, ps, m_addr, d_addr, lay, views, state, u, sat):  # type: ignore[no-untyped-def]
    fn = _kernel(pm, "actuate")
    return lambda pm, ps, m_addr, d_addr, lay, views, state, u, sat: fn(
        pm, ps, m_addr, d_addr, lay, views, state, u, sat
    )


@overload(record, inline="always")
def _record(pm, ps, prec, i):  # type: ignore[no-untyped-def]
    fn = _kernel(pm, "record")
    return lambda pm, ps, prec, i: fn(pm, ps, prec, i)


@njit(cache=True)
def clip(value, limit):
    """value limited to ±limit."""
    return min(limit, max(-limit, value))


def copy_rows(recording: NamedTuple, count: int) -> dict[str, np.ndarray]:
    """The first ``count`` rows of every field of a recording tuple, copied."""
    return {name: getattr(recording, name)[:count].copy() for name in recording._fields}

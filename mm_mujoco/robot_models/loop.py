"""A robot model's hooks in the compiled MuJoCo loop (:mod:`mm_mujoco.sim.kernel`).

The loop is one numba function for every model, as for every platform
(:mod:`mm_mujoco.sim.platforms.base`): it calls the hooks below, which numba resolves at compile time
by the type of the model's loop tuple (:meth:`~mm_mujoco.robot_models.base.RobotModel.loop_model`).
A model registers its hooks with :func:`register_loop_kernels`:

* ``read_speeds(mk, lay, views, state)``: write ν of the model's state from mjData (q is read
  by the loop: the same for every model);
* ``control(mk, state, args)`` → (u, G, G_v, G_w): the controller at a state (``args`` the
  model's kernel arguments); G_v, G_w the paper's generalised forces where the model uses them;
* ``bounds(mk, args)`` → (ν_max, δ) of the model's ν;
* ``remember(mk, state, args, g_v, g_w)``: keep what the model's extra states need from the
  controller evaluation at ``state`` (once per control period);
* ``advance(mk, state, h)``: step the model's extra states (the car's φ, σ) over one physics step
  in place, from what :func:`remember` kept;
* ``avoidance(mk, state, avoid_args)`` → the five families' avoidance values.

After editing a hook, delete the ``*.nbi``/``*.nbc`` cache files of :mod:`mm_mujoco.sim.kernel`.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from numba.extending import overload

from mm_mujoco.robot_models.kernel_hooks import HookTable

_HOOKS = HookTable("loop kernels", ("read_speeds", "control", "bounds", "remember", "advance", "avoidance"))


def register_loop_kernels(loop_class: type, **kernels: Callable[..., Any]) -> None:
    """Attach the njit hooks of the model whose loop tuple is ``loop_class``."""
    _HOOKS.register(loop_class, **kernels)


_kernel = _HOOKS.resolve


# Stubs the loop calls; numba picks the model's kernel by the type of mk (never in Python).
def read_speeds(mk, lay, views, state):  # type: ignore[no-untyped-def]
    raise NotImplementedError("a numba kernel hook")


def control(mk, state, args):  # type: ignore[no-untyped-def]
    raise NotImplementedError("a numba kernel hook")


def bounds(mk, args):  # type: ignore[no-untyped-def]
    raise NotImplementedError("a numba kernel hook")


def remember(mk, state, args, g_v, g_w):  # type: ignore[no-untyped-def]
    raise NotImplementedError("a numba kernel hook")


def advance(mk, state, h):  # type: ignore[no-untyped-def]
    raise NotImplementedError("a numba kernel hook")


def avoidance(mk, state, avoid_args):  # type: ignore[no-untyped-def]
    raise NotImplementedError("a numba kernel hook")


@overload(read_speeds, inline="always")
def _read_speeds(mk, lay, views, state):  # type: ignore[no-untyped-def]
    fn = _kernel(mk, "read_speeds")
    return lambda mk, lay, views, state: fn(mk, lay, views, state)


@overload(control, inline="always")
def _control(mk, state, args):  # type: ignore[no-untyped-def]
    fn = _kernel(mk, "control")
    return lambda mk, state, args: fn(mk, state, args)


@overload(bounds, inline="always")
def _bounds(mk, args):  # type: ignore[no-untyped-def]
    fn = _kernel(mk, "bounds")
    return lambda mk, args: fn(mk, args)


@overload(remember, inline="always")
def _remember(mk, state, args, g_v, g_w):  # type: ignore[no-untyped-def]
    fn = _kernel(mk, "remember")
    return lambda mk, state, args, g_v, g_w: fn(mk, state, args, g_v, g_w)


@overload(advance, inline="always")
def _advance(mk, state, h):  # type: ignore[no-untyped-def]
    fn = _kernel(mk, "advance")
    return lambda mk, state, h: fn(mk, state, h)


@overload(avoidance, inline="always")
def _avoidance(mk, state, avoid_args):  # type: ignore[no-untyped-def]
    fn = _kernel(mk, "avoidance")
    return lambda mk, state, avoid_args: fn(mk, state, avoid_args)

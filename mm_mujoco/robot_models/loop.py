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
* ``gain(mk, state, args)`` → g of u = −(δ∘ν + G)/g (the weights of Σ g_r ν_r u_r in L̇), read by
  the cancelling term of moving obstacles (paper model only; another model may return ones);
* ``remember(mk, state, args, g_v, g_w)``: keep what the model's extra states need from the
  controller evaluation at ``state`` (once per control period);
* ``advance(mk, state, h)``: step the model's extra states (the car's φ, σ) over one physics step
  in place, from what :func:`remember` kept;
* ``avoidance(mk, state, avoid_args)`` → the five families' avoidance values.

Numba checks a cached loop against its own file only: after editing a hook, run
``mm-mujoco cache clear``.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from mm_mujoco.robot_models.kernel_hooks import HookTable

_HOOKS = HookTable("loop kernels", __name__)


def register_loop_kernels(loop_class: type, **kernels: Callable[..., Any]) -> None:
    """Attach the njit hooks of the model whose loop tuple is ``loop_class``."""
    _HOOKS.register(loop_class, **kernels)


# The hooks the loop calls; numba picks the model's kernel by the type of mk (never in Python).
read_speeds = _HOOKS.declare("read_speeds", ("mk", "lay", "views", "state"))
control = _HOOKS.declare("control", ("mk", "state", "args"))
bounds = _HOOKS.declare("bounds", ("mk", "args"))
gain = _HOOKS.declare("gain", ("mk", "state", "args"))
remember = _HOOKS.declare("remember", ("mk", "state", "args", "g_v", "g_w"))
advance = _HOOKS.declare("advance", ("mk", "state", "h"))
avoidance = _HOOKS.declare("avoidance", ("mk", "state", "avoid_args"))

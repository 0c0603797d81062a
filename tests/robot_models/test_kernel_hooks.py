"""A hook declared once (HookTable.declare) is a stub that compiled code calls and numba resolves,
by the type of its first argument, to the kernel each variant registered."""

import inspect
from typing import NamedTuple

import pytest
from numba import njit

from mm_mujoco.robot_models.kernel_hooks import HookTable, forwarder


class Doubler(NamedTuple):
    scale: float


class Shifter(NamedTuple):
    offset: float


HOOKS = HookTable("test hooks", __name__)
apply = HOOKS.declare("apply", ("tup", "x", "y"))


@njit
def _double(tup, x, y):
    return tup.scale * (x + y)


@njit
def _shift(tup, x, y):
    return tup.offset + x - y


HOOKS.register(Doubler, apply=_double)
HOOKS.register(Shifter, apply=_shift)


@njit
def loop(tup, x, y):
    return apply(tup, x, y)


def test_compiled_code_calls_each_variants_kernel():
    assert loop(Doubler(2.0), 1.0, 3.0) == 8.0
    assert loop(Shifter(10.0), 1.0, 3.0) == 8.0
    assert loop(Shifter(0.5), 4.0, 1.0) == 3.5


def test_the_stub_has_the_declared_signature_and_raises_in_python():
    assert apply.__name__ == "apply" and apply.__module__ == __name__
    assert list(inspect.signature(apply).parameters) == ["tup", "x", "y"]
    with pytest.raises(NotImplementedError, match="apply: a numba kernel hook"):
        apply(Doubler(1.0), 1.0, 2.0)


def test_a_variant_missing_a_hook_or_a_hook_declared_twice_is_refused():
    with pytest.raises(TypeError, match="missing: apply"):
        HOOKS.register(Doubler)
    with pytest.raises(TypeError, match="declared twice"):
        HOOKS.declare("apply", ("tup",))


def test_forwarders_keep_the_arity():
    for arity in range(1, 10):
        assert forwarder(arity, lambda *a: a)(*range(arity)) == tuple(range(arity))
    with pytest.raises(TypeError, match="1 to 9 arguments, not 10"):
        forwarder(10, print)

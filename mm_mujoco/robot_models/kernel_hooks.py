"""A table of njit hooks that a compiled loop calls, resolved by numba at compile time by the
type of one tuple argument (a platform's model, a robot model's loop tuple): each variant gets
its own compiled, disk-cached specialisation of the loop, and no function is passed as an
argument (numba cannot disk-cache a kernel that takes one).

A hook is declared once (:meth:`HookTable.declare`): that makes the Python stub the loop calls
and registers its numba ``overload``, which forwards to the variant's kernel.
"""

from __future__ import annotations

import inspect
from collections.abc import Callable
from typing import Any

from numba.extending import overload

# numba's overload requires the typing function and the implementation to have the same
# positional parameters, and inlines the implementation from its bytecode, so a forwarder of
# each arity is written out (``*args`` would make numba pack and unpack a tuple instead).
_FORWARDERS: dict[int, Callable[[Callable[..., Any]], Callable[..., Any]]] = {
    1: lambda f: lambda a: f(a),
    2: lambda f: lambda a, b: f(a, b),
    3: lambda f: lambda a, b, c: f(a, b, c),
    4: lambda f: lambda a, b, c, d: f(a, b, c, d),
    5: lambda f: lambda a, b, c, d, e: f(a, b, c, d, e),
    6: lambda f: lambda a, b, c, d, e, g: f(a, b, c, d, e, g),
    7: lambda f: lambda a, b, c, d, e, g, h: f(a, b, c, d, e, g, h),
    8: lambda f: lambda a, b, c, d, e, g, h, i: f(a, b, c, d, e, g, h, i),
    9: lambda f: lambda a, b, c, d, e, g, h, i, j: f(a, b, c, d, e, g, h, i, j),
}


def forwarder(arity: int, target: Callable[..., Any]) -> Callable[..., Any]:
    """A function of exactly ``arity`` positional parameters that returns ``target(*them)``."""
    try:
        return _FORWARDERS[arity](target)
    except KeyError:
        raise TypeError(f"a kernel hook takes 1 to {max(_FORWARDERS)} arguments, not {arity}") from None


class HookTable:
    """The hooks a loop calls (:meth:`declare`) and each variant's kernels for them, keyed by
    the class of its tuple (:meth:`register`)."""

    def __init__(self, what: str, module: str) -> None:
        self.what, self.module = what, module  # ``module``: where the stubs live
        self.names: tuple[str, ...] = ()
        self._kernels: dict[type, dict[str, Callable[..., Any]]] = {}

    def declare(self, name: str, params: tuple[str, ...]) -> Callable[..., Any]:
        """The stub of hook ``name(*params)`` that compiled code calls.

        Numba replaces a call of the stub by the kernel registered for the type of its first
        argument, inlined; called from Python, the stub raises.
        """
        if name in self.names:
            raise TypeError(f"{self.what}: {name!r} declared twice")
        self.names += (name,)

        def stub(*args: Any) -> Any:
            raise NotImplementedError(f"{name}: a numba kernel hook, called only in compiled code")

        stub.__name__ = stub.__qualname__ = name
        stub.__module__ = self.module
        stub.__signature__ = inspect.Signature(  # type: ignore[attr-defined]
            [inspect.Parameter(p, inspect.Parameter.POSITIONAL_OR_KEYWORD) for p in params]
        )

        def implementation(*numba_types: Any) -> Callable[..., Any]:
            return forwarder(len(params), self.resolve(numba_types[0], name))

        overload(stub, inline="always")(forwarder(len(params), implementation))
        return stub

    def register(self, tuple_class: type, **kernels: Callable[..., Any]) -> None:
        """Attach the njit hooks (all of :attr:`names`) of the variant whose tuple is ``tuple_class``."""
        missing = set(self.names) - set(kernels)
        if missing:
            raise TypeError(f"{tuple_class.__name__}: {self.what} missing: {', '.join(sorted(missing))}")
        self._kernels[tuple_class] = kernels

    def __contains__(self, tuple_class: object) -> bool:
        return tuple_class in self._kernels

    def resolve(self, numba_type: Any, hook: str) -> Callable[..., Any]:
        """The hook of the variant a numba tuple type was made from (in an ``overload``)."""
        return self._kernels[numba_type.instance_class][hook]

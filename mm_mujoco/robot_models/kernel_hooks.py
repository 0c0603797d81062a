"""A table of njit hooks that a compiled loop calls, resolved by numba at compile time by the
type of one tuple argument (a platform's model, a robot model's loop tuple): each variant gets
its own compiled, disk-cached specialisation of the loop, and no function is passed as an
argument (numba cannot disk-cache a kernel that takes one)."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any


class HookTable:
    """The hooks (``names``) of each variant, keyed by the class of its tuple."""

    def __init__(self, what: str, names: tuple[str, ...]) -> None:
        self.what, self.names = what, names
        self._kernels: dict[type, dict[str, Callable[..., Any]]] = {}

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

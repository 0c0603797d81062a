"""One registry type for every family of named variants: backends, platforms, robot models,
guidance modes.

A :class:`Registry` is built once from its entries and never changes (no registration at import
time). Each entry is an object with a ``name``; the first entry is the family's default. A name
that is not registered is a :class:`UnknownNameError` (a :class:`~mm_mujoco.errors.ConfigError`)
that names the config field and lists the valid names.

>>> class Mode:
...     def __init__(self, name): self.name = name
>>> modes = Registry("guidance.mode", [Mode("none"), Mode("route")])
>>> modes.names()
('none', 'route')
>>> modes.get("route").name
'route'
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from types import MappingProxyType
from typing import Generic, Protocol, TypeVar

from mm_mujoco.errors import ConfigError


class Named(Protocol):
    """What a registry holds: an object that knows its own name."""

    @property
    def name(self) -> str: ...


T = TypeVar("T", bound=Named)


class UnknownNameError(ConfigError):
    """A name that is not in a registry; the message names the field and the valid names."""


class Registry(Generic[T]):
    """An immutable, ordered mapping name -> variant, for the config field ``field``."""

    def __init__(self, field: str, entries: Iterable[T]) -> None:
        by_name: dict[str, T] = {}
        for entry in entries:
            if entry.name in by_name:
                raise ValueError(f"{field}: {entry.name!r} is registered twice")
            by_name[entry.name] = entry
        if not by_name:
            raise ValueError(f"{field}: a registry needs at least one entry")
        self.field = field
        self._entries = MappingProxyType(by_name)

    def names(self) -> tuple[str, ...]:
        """The registered names, the default first."""
        return tuple(self._entries)

    @property
    def default(self) -> T:
        """The first registered entry."""
        return next(iter(self._entries.values()))

    def get(self, name: object, field: str | None = None) -> T:
        """The entry called ``name``; an :class:`UnknownNameError` naming ``field`` otherwise."""
        try:
            return self._entries[name]  # type: ignore[index]
        except (KeyError, TypeError):
            valid = ", ".join(self._entries)
            raise UnknownNameError(f"{field or self.field}: {name!r} is not one of {valid}") from None

    def __getitem__(self, name: str) -> T:
        return self.get(name)

    def __contains__(self, name: object) -> bool:
        return name in self._entries

    def values(self) -> tuple[T, ...]:
        """The entries, the default first."""
        return tuple(self._entries.values())

    def items(self) -> tuple[tuple[str, T], ...]:
        """(name, entry) pairs, the default first."""
        return tuple(self._entries.items())

    def __iter__(self) -> Iterator[T]:
        return iter(self._entries.values())

    def __len__(self) -> int:
        return len(self._entries)

    def __repr__(self) -> str:
        return f"Registry({self.field!r}, {list(self._entries)})"

"""The one strict YAML reader for configs, batch files and ``--set`` values.

``yaml.safe_load`` semantics, tightened where plain PyYAML lets bad input through or blow up:

* duplicate keys in a mapping are refused, naming the key and both lines (PyYAML keeps the last);
* nesting deeper than :data:`MAX_DEPTH` is refused while composing (PyYAML's composer recurses and
  ends in RecursionError);
* the document is measured as it will be *expanded* (an alias counts as a full copy of its anchor)
  right after composing, before any Python object is built: an alias bomb is refused in
  milliseconds, not after minutes and gigabytes of validation walking the shared lists;
  an alias that refers to itself (``&a [*a]``) is refused too;
* floats follow the YAML 1.2 core rule, so ``1e3`` and ``1e6`` are numbers as ``1.0e3`` is
  (YAML 1.1 requires a dot and reads ``1e6`` as a string), plus the ``.inf``/``.nan`` forms;
* tags that construct objects stay refused (SafeLoader), reported as a ConfigError.

Every failure is a :class:`~mm_mujoco.errors.ConfigError` with a one-line message.
"""

from __future__ import annotations

import os
import re
import stat
from pathlib import Path
from typing import Any

import yaml
from yaml.nodes import MappingNode, Node, SequenceNode

from mm_mujoco.errors import ConfigError

MAX_DEPTH = 64  # the deepest scenario path is ~6 levels; batch sweeps of nested lists a few more
MAX_NODES = 200_000  # expanded YAML nodes: ~100x a resolved 40-obstacle scenario, 10k-value sweeps
MAX_BYTES = 16 * 1024 * 1024  # a config file larger than this is not a config

# YAML 1.2 core schema float (a dot is optional), and the YAML 1.1 spellings of inf and nan.
_FLOAT = re.compile(
    r"""^(?:[-+]?(?:\.[0-9]+|[0-9]+(?:\.[0-9]*)?)(?:[eE][-+]?[0-9]+)?
    |[-+]?\.(?:inf|Inf|INF)
    |\.(?:nan|NaN|NAN))$""",
    re.X,
)


class StrictLoader(yaml.SafeLoader):
    """SafeLoader with bounded depth and expansion, unique keys and YAML 1.2 floats."""

    yaml_implicit_resolvers = {
        first: [(tag, regexp) for tag, regexp in resolvers if tag != "tag:yaml.org,2002:float"]
        for first, resolvers in yaml.SafeLoader.yaml_implicit_resolvers.items()
    }

    def __init__(self, stream: Any) -> None:
        super().__init__(stream)
        self._depth = 0

    def compose_node(self, parent: Node | None, index: Any) -> Node:
        self._depth += 1
        try:
            if self._depth > MAX_DEPTH:
                mark = self.peek_event().start_mark
                raise ConfigError(f"nesting deeper than {MAX_DEPTH} levels at line {mark.line + 1}")
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1

    def construct_object(self, node: Node, deep: bool = False) -> Any:
        """A value a constructor cannot build (``!!int x``, a date 2001-13-45, an integer of
        more than Python's 4300 digits) is a ConfigError naming its line."""
        try:
            return super().construct_object(node, deep=deep)
        except (ConfigError, yaml.YAMLError):
            raise
        except (ValueError, KeyError, TypeError, ArithmeticError):
            value = node.value if isinstance(node.value, str) else ""
            shown = repr(value) if len(value) <= 40 else f"{value[:20]!r}... ({len(value)} characters)"
            line = node.start_mark.line + 1
            raise ConfigError(f"line {line}: {shown} is not a valid {_tag(node)}") from None

    def construct_mapping(self, node: MappingNode, deep: bool = False) -> dict[Any, Any]:
        seen: dict[Any, int] = {}
        for key_node, _ in node.value:
            if key_node.tag == "tag:yaml.org,2002:merge":
                continue  # `<<: *base` then overriding a merged key is YAML's intent, not a duplicate
            key = self.construct_object(key_node, deep=deep)
            line = key_node.start_mark.line + 1
            try:
                if key in seen:
                    raise ConfigError(f"duplicate key {key!r} at line {line} (first at line {seen[key]})")
                seen[key] = line
            except TypeError:
                continue  # an unhashable key: the base class reports it
        return super().construct_mapping(node, deep=deep)


def _tag(node: Node) -> str:
    """``!!int`` for the core schema's tags, the tag itself otherwise."""
    return node.tag.replace("tag:yaml.org,2002:", "!!")


StrictLoader.add_implicit_resolver("tag:yaml.org,2002:float", _FLOAT, list("-+.0123456789"))


def _expanded_size(root: Node) -> int:
    """Nodes of the document with every alias expanded; refuses past MAX_NODES or a cycle.

    Sizes are memoised per node, so the walk costs the composed (small) graph, not the expansion.
    """
    sizes: dict[int, int] = {}
    open_nodes: set[int] = set()

    def size(node: Node) -> int:
        key = id(node)
        if key in sizes:
            return sizes[key]
        if key in open_nodes:
            raise ConfigError(f"an alias refers to itself (line {node.start_mark.line + 1})")
        open_nodes.add(key)
        total = 1
        if isinstance(node, SequenceNode):
            total += sum(size(item) for item in node.value)
        elif isinstance(node, MappingNode):
            total += sum(size(k) + size(v) for k, v in node.value)
        open_nodes.discard(key)
        if total > MAX_NODES:
            raise ConfigError(
                f"the document expands to more than {MAX_NODES} values (aliases counted in full; "
                f"line {node.start_mark.line + 1})"
            )
        sizes[key] = total
        return total

    return size(root)


def loads(text: str, where: str = "<text>") -> Any:
    """Parse one YAML document strictly; ``where`` prefixes every error message."""
    loader = None
    try:
        loader = StrictLoader(text)  # reads the text: a control character is refused here
        node = loader.get_single_node()
        if node is None:
            return None
        _expanded_size(node)
        return loader.construct_document(node)
    except ConfigError as exc:
        raise ConfigError(f"{where}: {exc}") from None
    except yaml.constructor.ConstructorError as exc:
        mark = exc.problem_mark
        at = f" (line {mark.line + 1})" if mark else ""
        what = "YAML tag not allowed" if "constructor for the tag" in str(exc.problem) else "invalid YAML"
        raise ConfigError(f"{where}: {what}{at}: {exc.problem}") from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        at = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise ConfigError(f"{where}: invalid YAML{at}: {problem}") from None
    except RecursionError:  # a guard of last resort: the depth bound should come first
        raise ConfigError(f"{where}: nesting too deep") from None
    finally:
        if loader is not None:
            loader.dispose()


def read_text(path: str | Path) -> str:
    """The text of a config file; a missing, unreadable, non-regular or huge file is a ConfigError.

    The file type is checked before opening, so a FIFO never blocks the reader.
    """
    path = Path(path)
    try:
        info = path.stat()
    except FileNotFoundError:
        raise ConfigError(f"{path}: no such config file") from None
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read the config file ({exc.strerror})") from None
    if stat.S_ISDIR(info.st_mode):
        raise ConfigError(f"{path}: is a directory, not a config file")
    if not stat.S_ISREG(info.st_mode):
        raise ConfigError(f"{path}: not a regular file (a FIFO, socket or device), not a config file")
    if info.st_size > MAX_BYTES:
        raise ConfigError(f"{path}: {info.st_size} bytes; a config file is at most {MAX_BYTES}")
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
        with os.fdopen(fd, "rb") as fh:  # the size it has, then whatever it grew by, up to the cap
            data = fh.read(info.st_size + 1)
            if len(data) > info.st_size:
                data += fh.read(MAX_BYTES + 1 - len(data))
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read the config file ({exc.strerror})") from None
    if len(data) > MAX_BYTES:  # it grew while being read
        raise ConfigError(f"{path}: more than {MAX_BYTES} bytes; a config file is at most {MAX_BYTES}")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError:
        raise ConfigError(f"{path}: not a UTF-8 text file") from None


def load_file(path: str | Path) -> Any:
    """Read and parse one YAML file strictly (see the module doc)."""
    return loads(read_text(path), str(path))


__all__ = ["MAX_BYTES", "MAX_DEPTH", "MAX_NODES", "StrictLoader", "load_file", "loads", "read_text"]

"""The package is a stack of layers (docs/design.md): a module imports only from its own layer or
the ones below it, and the top level holds only the entry points and the core types."""

from pathlib import Path

from test_import_graph import import_graph

import mm_mujoco

PACKAGE = Path(mm_mujoco.__file__).parent

# bottom first; a name is a top-level module or a subpackage of mm_mujoco
LAYERS: tuple[tuple[str, ...], ...] = (
    ("errors", "registry"),
    ("scenario", "lbcs"),  # the resolved scenario and the paper's math over it
    ("robot_models",),
    ("outcomes",),
    ("guidance",),
    ("config",),
    ("runs",),
    ("ode", "sim"),
    ("report",),
    ("render",),
    ("api",),
    ("fidelity", "batch", "tune", "envs"),
    ("cli", "__main__", "env", "policies", "gym_env"),
)
MAX_TOP_LEVEL_MODULES = 12


def layer_of(module: str) -> int:
    """The index of the layer holding ``mm_mujoco.<first part>...``; the root package is on top."""
    if module == "mm_mujoco":
        return len(LAYERS)
    head = module.split(".")[1]
    for index, names in enumerate(LAYERS):
        if head in names:
            return index
    raise AssertionError(f"{module} is in no layer: add {head!r} to LAYERS")


def test_every_module_belongs_to_a_layer() -> None:
    for module in import_graph():
        layer_of(module)


def test_imports_only_go_down() -> None:
    upward = [
        f"{module} (layer {layer_of(module)}) imports {target} (layer {layer_of(target)})"
        for module, targets in sorted(import_graph().items())
        for target in sorted(targets)
        if layer_of(target) > layer_of(module)
    ]
    assert not upward, "\n".join(upward)


def test_the_top_level_holds_few_modules() -> None:
    modules = sorted(p.stem for p in PACKAGE.glob("*.py"))
    assert len(modules) <= MAX_TOP_LEVEL_MODULES, modules


def test_each_layer_folder_is_a_package() -> None:
    folders = [p for p in PACKAGE.iterdir() if p.is_dir() and p.name not in {"__pycache__", "configs"}]
    assert folders and all((folder / "__init__.py").is_file() for folder in folders)

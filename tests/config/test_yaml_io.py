"""The strict YAML reader: each class of hostile YAML is refused fast, with one line.

Every test goes through the public readers (``load_yaml``, ``load_scenario``, ``parse_override``).
"""

import os
import time
import tracemalloc

import pytest

import mm_mujoco as mm
from mm_mujoco.config.load import load_yaml, parse_override
from mm_mujoco.errors import ConfigError


@pytest.fixture
def load(tmp_path):
    def read(text):
        path = tmp_path / "doc.yaml"
        path.write_text(text)
        return load_yaml(path)

    return read


def _bomb(levels: int = 9, width: int = 9) -> str:
    """A billion-laughs document (width**levels values) routed into a real key."""
    lines = ['l0: &l0 ["lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol"]']
    for k in range(1, levels):
        lines.append(f"l{k}: &l{k} [" + ", ".join([f"*l{k - 1}"] * width) + "]")
    lines.append(f"robot: {{links: *l{levels - 1}}}")
    return "\n".join(lines) + "\n"


def test_an_alias_bomb_is_refused_while_loading_fast_and_small(load):
    tracemalloc.start()
    start = time.process_time()
    with pytest.raises(ConfigError, match="expands to more than") as info:
        load(_bomb())
    cpu = time.process_time() - start
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert "\n" not in str(info.value)
    # 9**9 values if expanded; the refusal walks the ~90-node composed graph (measured: ~10 ms,
    # < 1 MB). Bounds far above that and far below any expansion (main: 60-82 s, 3.1 GB).
    assert cpu < 5.0 and peak < 20e6


def test_an_alias_that_refers_to_itself_is_refused(load):
    with pytest.raises(ConfigError, match="refers to itself"):
        load("a: &a [1, *a]\n")


@pytest.mark.parametrize(
    "text",
    ["a: " + "[" * 5000 + "]" * 5000, "a:\n" + "- " * 5000 + "x\n"],
    ids=["flow", "block"],
)
def test_nesting_deeper_than_the_bound_is_refused_not_a_recursion_error(load, text):
    with pytest.raises(ConfigError, match="nesting deeper than 64 levels"):
        load(text)


@pytest.mark.parametrize(
    "text, line, first",
    [("a: 1\nb: 2\na: 3\n", 3, 1), ("sim: {t_max: 1, t_max: 2}\n", 1, 1), ("x:\n  y: 1\n  y: 2\n", 3, 2)],
)
def test_duplicate_keys_are_refused_naming_the_key_and_line(load, text, line, first):
    with pytest.raises(ConfigError, match=f"duplicate key '.+' at line {line} \\(first at line {first}\\)"):
        load(text)


def test_a_merge_key_may_be_overridden_without_counting_as_a_duplicate(load):
    assert load("b: &b {x: 1, y: 2}\nc:\n  <<: *b\n  x: 3\n")["c"] == {"x": 3, "y": 2}


@pytest.mark.parametrize(
    "text, value",
    [("1e3", 1000.0), ("1e6", 1e6), ("-2E-3", -0.002), ("1.5e+2", 150.0), (".5", 0.5), ("3.", 3.0),
     (".inf", float("inf")), ("-.inf", float("-inf")), ("7", 7), ("'1e3'", "1e3")],
)  # fmt: skip
def test_floats_follow_the_yaml_1_2_rule(load, text, value):
    got = load(f"v: {text}\n")["v"]
    assert got == value and type(got) is type(value)
    assert parse_override(f"v={text}")[1] == value


def test_1e6_is_a_number_in_every_field(tmp_path):
    path = tmp_path / "c.yaml"
    path.write_text("sim: {t_max: 1e3}\nobstacles: {random: {seed: 1e0, ellipses: 2e0, rods: 1e0}}\n")
    by_file = mm.load_scenario(path)
    by_set = mm.load_scenario(path, overrides=[parse_override("sim.t_max=1e3")])
    assert by_file.sim.t_max == by_set.sim.t_max == 1000.0
    assert by_file.ellipse_center.shape == (2, 2) and by_file.rod_start.shape == (1, 2)


def test_object_constructing_tags_stay_refused(load):
    with pytest.raises(ConfigError, match="YAML tag not allowed"):
        load("a: !!python/object/apply:os.system ['true']\n")


def test_a_directory_and_a_fifo_are_named_as_such(tmp_path):
    with pytest.raises(ConfigError, match="is a directory"):
        load_yaml(tmp_path)
    fifo = tmp_path / "fifo.yaml"
    os.mkfifo(fifo)
    with pytest.raises(ConfigError, match="not a regular file"):
        load_yaml(fifo)  # must not block on open
    with pytest.raises(ConfigError, match="no such config file"):
        load_yaml(tmp_path / "missing.yaml")


def test_an_unreadable_file_is_a_config_error(tmp_path, monkeypatch):
    path = tmp_path / "c.yaml"
    path.write_text("sim: {t_max: 1}\n")
    real_open = os.open

    def denied(file, *args, **kwargs):
        if os.fspath(file) == os.fspath(path):
            raise PermissionError(13, "Permission denied", str(file))
        return real_open(file, *args, **kwargs)

    monkeypatch.setattr(os, "open", denied)  # root ignores chmod: fail the open itself
    monkeypatch.setattr("builtins.open", lambda f, *a, **k: denied(f) if os.fspath(f) == os.fspath(path) else open(f, *a, **k))
    with pytest.raises(ConfigError, match="cannot read the config file \\(Permission denied\\)"):
        load_yaml(path)

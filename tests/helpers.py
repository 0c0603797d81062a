"""Helpers the tests share (scenarios, random legal states, finite differences, leg checks)."""

import math
from pathlib import Path

import imageio
import numpy as np

import mm_mujoco as mm
from mm_mujoco.config.load import domain_violations
from mm_mujoco.robot_models import model_of


def chain_config(n: int, **extra):
    """The Table II robot generalised to n links (the same initial pose pattern), no obstacles."""
    theta = [0.0, math.pi / 3] + [-math.pi / 4] * (n - 1)
    raw = {
        "robot": {"links": [0.8] * n, "limits": {"omega_max": [1.0] * n}},
        "initial": {"theta": theta, "omega": [0.05] * (n + 1)},
    }
    raw.update(extra)
    return raw


def random_legal_states(scenario, count, seed=0):
    """States drawn around the workspace and inside D(L) (every avoidance function > 0)."""
    rng = np.random.default_rng(seed)
    n = scenario.n
    model = model_of(scenario)
    bounds = model.nu_bounds(scenario)
    nu = model.nu_slice(n)
    states = []
    while len(states) < count:
        x = np.empty(model.state_dim(n))
        x[:2] = rng.uniform(5, scenario.workspace - 5)
        x[2] = rng.uniform(-math.pi, math.pi)
        x[3] = rng.uniform(-1.4, 1.4)
        x[4 : n + 3] = rng.choice([-1, 1], n - 1) * rng.uniform(0.2, 2.9, n - 1)
        x[nu] = rng.uniform(-0.8, 0.8, bounds.size) * bounds
        if x.size > nu.stop:  # the car's steering angle and gear
            x[nu.stop :] = [rng.uniform(-0.9, 0.9) * scenario.phi_max, rng.uniform(-1, 1)]
        if not domain_violations(scenario, x):
            states.append(x)
    return states


def central_gradient(fn, x, h=1e-8):
    """∂fn/∂x by central differences in long double, step h·max(1, |x_i|)."""
    xl = x.astype(np.longdouble)
    fd = np.empty(x.size)
    for i in range(x.size):
        step = np.longdouble(h) * max(1.0, abs(x[i]))
        plus, minus = xl.copy(), xl.copy()
        plus[i] += step
        minus[i] -= step
        fd[i] = float((fn(plus) - fn(minus)) / (2 * step))
    return fd


def leg_index(run):
    """The leg each sample belongs to (route guidance), from the run's switch times."""
    return np.searchsorted(np.asarray(run.extra_summary["switch_times"]), run.t, side="left")


def assert_lyapunov_recomputed_and_monotone_per_leg(run, lyap):
    """L recomputed from the states equals the recorded L, and never rises within a leg."""
    np.testing.assert_allclose(lyap, run.L, rtol=1e-12)
    legs = leg_index(run)
    for j in np.unique(legs):
        values = lyap[legs == j]
        assert np.all(np.diff(values) <= 1e-9 * np.maximum(1.0, np.abs(values[:-1])))


def snapshot(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def beside(folder: Path) -> list[str]:
    """What lies next to the run folder: must be nothing (no stage, lock or temporary)."""
    return sorted(p.name for p in folder.parent.iterdir() if p != folder)


def near_scene(**extra):
    raw = chain_config(
        3,
        target={"center": [1.0, 8.0], "radius": 0.5},
        sim={"t_max": 40.0},
        obstacles={"rods": [{"start": [8.0, 10.0], "end": [8.0, 12.0]}]},
        **extra,
    )
    raw["robot"]["model"] = "car"
    raw["initial"].pop("omega")  # the car's default ω1..ωn
    return mm.load_scenario(raw)


def car_wall_scene(mode, **extra):
    """A rod wall between start and target (as test_guidance's), driven by the car model."""
    raw = chain_config(
        3,
        target={"center": [16.0, 6.0], "radius": 0.5},
        obstacles={"rods": [{"start": [10.0, 0.0], "end": [10.0, 12.0]}]},
        guidance={"mode": mode},
        sim={"t_max": 600.0},
        **extra,
    )
    raw["robot"]["model"] = "car"
    raw["initial"].pop("omega")  # the car's default ω1..ωn
    return mm.load_scenario(raw)


def decode(path):
    """(frames (T, h, w, 3), metadata) of an mp4, read back through imageio's ffmpeg plugin."""
    with imageio.get_reader(path, format="FFMPEG") as reader:
        meta = reader.get_meta_data()
        frames = np.array([frame for frame in reader])
    return frames, meta


REPO = Path(__file__).resolve().parents[1]
FREE = str(REPO / "configs" / "obstacle_free.yaml")  # the bundled obstacle-free config


def wall_scene(evade: bool):
    """The evasion's scene: a 30 × 12 m corridor; the robot at rest by the bottom wall heading +x
    to the target 20 m ahead; a 4 m rod 5.5 m above its route coming down at 0.8 m/s (it reflects
    at the wall)."""
    guidance = {"mode": "route", "lookahead": 15.0, "stretch": 2.5, "pull": 4.0}
    if evade:
        guidance["evade"] = {}
    return mm.load_scenario(
        {
            "workspace": {"width": 30.0, "height": 12.0},
            "initial": {"ee": [6.0, 2.5], "theta": [0.0, 0.6, -0.5, -0.3], "v0": 0.0, "omega": [0, 0, 0, 0]},
            "target": {"center": [26.0, 2.5], "radius": 0.5},
            "obstacles": {
                "rods": [
                    {
                        "start": [9.0, 8.0],
                        "end": [13.0, 8.0],
                        "motion": {"type": "linear", "velocity": [0.0, -0.8]},
                    }
                ]
            },
            "guidance": guidance,
            "sim": {"t_max": 200.0},
        }
    )

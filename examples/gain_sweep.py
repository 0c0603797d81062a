"""Sweep a controller gain from Python: δ (the velocity damping of Theorem 1) over a few values.

    python examples/gain_sweep.py [CONFIG] [--deltas 100 250 500] [--backend ode|mujoco] [--t-max S]

Each value is a scenario override (the same `--set gains.delta=...` the CLI takes); each scenario is
stepped in the environment with the Lyapunov policy. For hundreds of runs use `mm-mujoco batch`.
"""

import argparse
import sys

from mm_mujoco import load_scenario
from mm_mujoco.envs.env import MobileManipulatorEnv
from mm_mujoco.envs.policies import LbcsPolicy


def sweep(config, deltas, backend="ode", platform="wheeled", t_max=None):
    """Yield (δ, outcome, end time [s], final distance [m]) for each δ."""
    for delta in deltas:
        overrides = [("gains.delta", delta)] + ([] if t_max is None else [("sim.t_max", t_max)])
        scenario = load_scenario(config, overrides=overrides)
        env = MobileManipulatorEnv(scenario, backend=backend, platform=platform)
        policy = LbcsPolicy(scenario)
        step = env.reset()
        while not step.last():
            step = env.step(policy(step.observation))
        yield delta, str(env.outcome), env.t, float(step.observation["distance"])


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("config", nargs="?", default=None, help="scenario YAML (default: the paper scenario)")
    parser.add_argument("--deltas", type=float, nargs="+", default=[100.0, 250.0, 500.0])
    parser.add_argument("--backend", choices=("ode", "mujoco"), default="ode")
    parser.add_argument("--platform", choices=("wheeled", "ideal"), default="wheeled")
    parser.add_argument("--t-max", type=float, default=None, help="override sim.t_max [s]")
    args = parser.parse_args(argv)
    print(f"{'delta':>8}  {'outcome':<22}{'t [s]':>8}{'distance [m]':>14}")
    rows = sweep(args.config, args.deltas, args.backend, args.platform, args.t_max)
    for delta, outcome, t, distance in rows:
        print(f"{delta:>8g}  {outcome:<22}{t:>8.2f}{distance:>14.3f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

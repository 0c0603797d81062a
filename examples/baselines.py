"""Compare policies by outcome: the Lyapunov controller against a proportional and a random baseline.

    python examples/baselines.py [CONFIG] [--backend ode|mujoco] [--platform wheeled|ideal] [--t-max S]

Each policy drives the same scenario from the same start; the table gives how each episode ended.
"""

import argparse
import sys

from mm_mujoco import load_scenario
from mm_mujoco.envs.env import MobileManipulatorEnv
from mm_mujoco.envs.policies import LbcsPolicy, ProportionalPolicy, RandomPolicy


def evaluate(env, policy):
    """One episode: (outcome, end time [s], final distance to the target [m], steps)."""
    step, steps = env.reset(), 0
    while not step.last():
        step = env.step(policy(step.observation))
        steps += 1
    return str(env.outcome), env.t, float(step.observation["distance"]), steps


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("config", nargs="?", default=None, help="scenario YAML (default: the paper scenario)")
    parser.add_argument("--backend", choices=("ode", "mujoco"), default="ode")
    parser.add_argument("--platform", choices=("wheeled", "ideal"), default="wheeled")
    parser.add_argument("--t-max", type=float, default=None, help="override sim.t_max [s]")
    args = parser.parse_args(argv)
    overrides = [] if args.t_max is None else [("sim.t_max", args.t_max)]
    scenario = load_scenario(args.config, overrides=overrides)
    env = MobileManipulatorEnv(scenario, backend=args.backend, platform=args.platform)
    policies = {
        "lbcs": LbcsPolicy(scenario),
        "proportional": ProportionalPolicy(scenario),
        "random": RandomPolicy(scenario, seed=0),
    }
    print(f"{'policy':<14}{'outcome':<22}{'t [s]':>8}{'distance [m]':>14}{'steps':>8}")
    for name, policy in policies.items():
        outcome, t, distance, steps = evaluate(env, policy)
        print(f"{name:<14}{outcome:<22}{t:>8.2f}{distance:>14.3f}{steps:>8}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

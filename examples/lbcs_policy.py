"""Step the environment with the Lyapunov controller as a policy, and check it ends as `mm-mujoco run` does.

    python examples/lbcs_policy.py [CONFIG] [--backend mujoco|ode] [--platform wheeled|ideal] [--t-max S]

Prints the environment's outcome next to the one `mm-mujoco run` (the library's `api.simulate`) records
for the same scenario; exits 1 if they differ.
"""

import argparse
import sys
import time

from mm_mujoco import api, load_scenario
from mm_mujoco.envs.env import MobileManipulatorEnv
from mm_mujoco.envs.policies import LbcsPolicy


def run_episode(env, policy):
    """Step from reset to the episode's end; the sum of the rewards (−ΔL per step)."""
    step = env.reset()
    total = 0.0
    while not step.last():
        step = env.step(policy(step.observation))
        total += step.reward
    return total


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("config", nargs="?", default=None, help="scenario YAML (default: the paper scenario)")
    parser.add_argument("--backend", choices=("mujoco", "ode"), default="mujoco")
    parser.add_argument("--platform", choices=("wheeled", "ideal"), default="wheeled")
    parser.add_argument("--t-max", type=float, default=None, help="override sim.t_max [s]")
    args = parser.parse_args(argv)
    overrides = [] if args.t_max is None else [("sim.t_max", args.t_max)]
    scenario = load_scenario(args.config, overrides=overrides)

    env = MobileManipulatorEnv(scenario, backend=args.backend, platform=args.platform)
    start = time.perf_counter()
    decrease = run_episode(env, LbcsPolicy(scenario))
    print(
        f"environment: {env.outcome} — {env.message} (L fell by {decrease:.4g}; "
        f"{env.clipped_steps} clipped actions; {time.perf_counter() - start:.1f} s wall)"
    )
    run = api.simulate(scenario, args.backend, platform=args.platform)
    print(f"mm-mujoco run: {run.outcome} — {run.message}")
    return 0 if env.outcome == run.outcome else 1


if __name__ == "__main__":
    sys.exit(main())

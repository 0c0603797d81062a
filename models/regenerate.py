"""Regenerate models/*.xml from the bundled configs: python models/regenerate.py"""

from mm_mujoco.sim.mjcf import regenerate_models

if __name__ == "__main__":
    for path in regenerate_models():
        print(path)

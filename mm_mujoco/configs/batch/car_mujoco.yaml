# The car model with route guidance in wheeled MuJoCo over the 100 Table II layouts of
# car_guided_seeds.yaml (its ODE batch): the car's fidelity target (the same outcome as the ODE in
# ≥ 95 % of the seeds, end-effector paths within Fréchet 0.2 m where both arrive).
#   mm-mujoco batch configs/batch/car_mujoco.yaml --out runs/car_mujoco --workers 2
base: ../car_guided.yaml
sweep:
  obstacles.random.seed: {range: [0, 100]}
run:
  backend: mujoco
  platform: wheeled
  figures: false

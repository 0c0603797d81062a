# The car model with route guidance over the 100 Table II layouts of paper_seeds.yaml (the car's
# ODE target: ≥ 90 % reached, no violation).
#   mm-mujoco batch configs/batch/car_guided_seeds.yaml --out runs/car_guided_seeds --workers 2
base: ../car_guided.yaml
sweep:
  obstacles.random.seed: {range: [0, 100]}
run:
  backend: ode
  wall_limit_s: 300

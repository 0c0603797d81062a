# The car model against the paper's, both with route guidance: the 100 Table II layouts
# of paper_seeds.yaml, each run with robot.model paper and car.
#   mm-mujoco batch configs/batch/car_vs_paper_guided.yaml --out runs/car_vs_paper_guided --workers 2
base: ../car_guided.yaml
sweep:
  obstacles.random.seed: {range: [0, 100]}
  robot.model: [paper, car]
run:
  backend: ode
  wall_limit_s: 300

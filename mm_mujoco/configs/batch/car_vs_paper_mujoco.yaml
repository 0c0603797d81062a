# The car model against the paper's, both with route guidance, in wheeled MuJoCo: the
# 100 Table II layouts of paper_seeds.yaml, each run with robot.model paper and car (the settings of
# car_guided.yaml; car_vs_paper_guided.yaml is the same pair in the ODE backend).
#   mm-mujoco batch configs/batch/car_vs_paper_mujoco.yaml --out runs/car_vs_paper_mujoco --workers 2
base: ../car_guided.yaml
sweep:
  obstacles.random.seed: {range: [0, 100]}
  robot.model: [paper, car]
run:
  backend: mujoco
  platform: wheeled
  figures: false

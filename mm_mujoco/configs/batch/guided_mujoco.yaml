# Route guidance in the MuJoCo backend: the 100 Table II layouts of paper_seeds.yaml,
# each run on the ideal platform (the ideal model in MuJoCo: compare its outcomes with the guided
# ODE's, guided_vs_faithful.yaml's route half) and on the wheeled car (rear-wheel drive,
# Ackermann steering: its turn limit and its contacts are what this batch measures).
# The ideal platform keeps paper_guided.yaml's pull of 4; the wheeled car runs without it
# (guidance.pull 1), the setting these measurements were made with (docs/guidance.md).
#   mm-mujoco batch configs/batch/guided_mujoco.yaml --out runs/guided_mujoco --workers 2
base: ../paper_guided.yaml
sweep:
  obstacles.random.seed: {range: [0, 100]}
  mujoco.platform: [ideal, wheeled]
  guidance.pull: [4.0, 1.0]
zip:
  - [mujoco.platform, guidance.pull]
run:
  backend: mujoco
  wall_limit_s: 900

# How often does the paper's controller arrive? 100 random Table II layouts (20 ellipses and
# 20 rods each, seeds 0..99) for the paper's 3-link robot, ideal ODE model.
#   mm-mujoco batch configs/batch/paper_seeds.yaml --out runs/paper_seeds --workers 2
base: ../paper_3mm.yaml
sweep:
  obstacles.random.seed: {range: [0, 100]}
run:
  backend: ode
  wall_limit_s: 300

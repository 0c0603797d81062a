# Moving obstacles (docs/moving_obstacles.md): the Table II layouts of paper_guided.yaml with a
# quarter of the ellipses and rods moving straight at 0.1-0.3 m/s (reflecting at the walls),
# guided, ODE: the arrival and collision targets over 100 layouts.
#   mm-mujoco batch configs/batch/moving_guided.yaml --out runs/moving_guided --workers 2
base: ../paper_guided.yaml
sweep:
  obstacles.random.seed: {range: [0, 100]}
  obstacles.random.moving: [{fraction: 0.25, speed: [0.1, 0.3]}]
  guidance.evade: [{}]    # the evasion of moving obstacles at its defaults (docs/moving_obstacles.md)
run:
  backend: ode
  wall_limit_s: 900

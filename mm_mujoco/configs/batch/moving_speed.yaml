# Moving obstacles (docs/moving_obstacles.md): arrival and collision rates against obstacle speed.
# The Table II layouts of paper_guided.yaml with a quarter of the obstacles moving straight at one
# speed (min = max) from 0 to 1 m/s, ODE backend. At speed 0 the drawn obstacles stand still:
# that point is the fixed layout itself (planned around, bit-identical to paper_guided.yaml).
#   mm-mujoco batch configs/batch/moving_speed.yaml --out runs/moving_speed --workers 2
base: ../paper_guided.yaml
sweep:
  obstacles.random.seed: {range: [0, 20]}
  obstacles.random.moving: [{fraction: 0.25, speed: [0.0, 0.0]}, {fraction: 0.25, speed: [0.25, 0.25]},
                            {fraction: 0.25, speed: [0.5, 0.5]}, {fraction: 0.25, speed: [0.75, 0.75]},
                            {fraction: 0.25, speed: [1.0, 1.0]}]
  guidance.evade: [{}]    # the evasion of moving obstacles at its defaults (docs/moving_obstacles.md)
run:
  backend: ode
  wall_limit_s: 900

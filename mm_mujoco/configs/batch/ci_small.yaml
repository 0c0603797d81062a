# A small batch CI runs end to end (a few seconds): two gains × three sparse random layouts
# (3 ellipses, 3 rods) on a 20 m × 20 m workspace, 30 s of simulated time each.
#   mm-mujoco batch configs/batch/ci_small.yaml --out runs/ci_small --workers 2
base:
  workspace: {width: 20.0, height: 20.0}
  target: {center: [15.0, 14.0], radius: 0.5}
  obstacles:
    random: {seed: 0, ellipses: 3, rods: 3}
  sim: {t_max: 30.0}
sweep:
  gains.delta: [100.0, 500.0]
  obstacles.random.seed: {range: [0, 3]}
run:
  backend: ode
  wall_limit_s: 60

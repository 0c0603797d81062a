# Tune the car model (robot.model: car, configs/car_guided.yaml) in the ideal backend: δ, β, the
# steering servo's gain, look-ahead, spacing, pull and the final leg's recovery.
#   mm-mujoco tune configs/tune/car_ode.yaml --out runs/tune_car_ode --workers 2
base: ../car_guided.yaml
run: {backend: ode, model: car, wall_limit_s: 180}
search:
  gains.delta: {low: 50, high: 1000, log: true}
  gains.beta: {low: 0.5, high: 10.0, log: true}
  robot.car.steer_gain: {low: 1.0, high: 6.0}
  guidance.lookahead: {low: 0.0, high: 20.0}
  guidance.spacing: {low: 2.0, high: 6.0}
  guidance.pull: {low: 1.0, high: 4.0}
  guidance.final_patience: {choices: [0.0, 30.0, 60.0]}
seeds:
  train: {range: [0, 20]}
  heldout: {range: [1000, 1100]}
objectives: [arrival_rate, median_time]
sampler: tpe
budget: {trials: 40}
prune: {rung: 5, min_rate: 0.75}
select: {min_rate: 0.95}

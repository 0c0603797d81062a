# Tune the car model (robot.model: car, configs/car_guided.yaml) on the wheeled car in MuJoCo
# (configs/batch/car_mujoco.yaml runs it): δ, β, the steering servo's gain, look-ahead, spacing,
# pull and the final leg's recovery. A car run in wheeled MuJoCo costs several times its ODE run
# (configs/tune/car_ode.yaml): plan on a cluster (--executor dask --address ...).
#   mm-mujoco tune configs/tune/car_wheeled.yaml --out runs/tune_car_wheeled --workers 2
base: ../car_guided.yaml
run: {backend: mujoco, platform: wheeled, model: car, wall_limit_s: 900}
search:
  gains.delta: {low: 120, high: 800, log: true}
  gains.beta: {low: 0.5, high: 10.0, log: true}
  robot.car.steer_gain: {low: 1.0, high: 6.0}
  guidance.lookahead: {low: 0.0, high: 20.0}
  guidance.spacing: {low: 2.0, high: 6.0}
  guidance.pull: {low: 1.0, high: 2.5}
  guidance.final_patience: {choices: [0.0, 30.0, 60.0]}
seeds:
  train: {range: [0, 20]}
  heldout: {range: [1000, 1100]}
objectives: [arrival_rate, median_time]
sampler: tpe
budget: {trials: 40}
prune: {rung: 5, min_rate: 0.9}
select: {min_rate: 0.95}

# Tune the paper model's guided settings on the wheeled car in MuJoCo (rear-wheel drive, Ackermann
# steering; configs/batch/guided_mujoco.yaml runs it with pull 1). A MuJoCo run costs ~10x an ODE
# run: plan on a cluster (--executor dask --address ...) or a few cores for hours.
#   mm-mujoco tune configs/tune/paper_wheeled.yaml --out runs/tune_paper_wheeled --workers 2
base: ../paper_guided.yaml
set: {guidance.pull: 1.0}
run: {backend: mujoco, platform: wheeled, wall_limit_s: 900}
search:
  gains.delta: {low: 100, high: 1000, log: true}
  guidance.pull: {low: 1.0, high: 4.0}
  guidance.stretch: {low: 0.0, high: 5.0}
  guidance.lookahead: {low: 5.0, high: 25.0}
  guidance.spacing: {low: 2.0, high: 6.0}
  guidance.final_patience: {choices: [0.0, 30.0, 60.0]}
seeds:
  train: {range: [0, 20]}
  heldout: {range: [1000, 1100]}
objectives: [arrival_rate, median_time]
sampler: tpe
budget: {trials: 40}
prune: {rung: 5, min_rate: 0.75}
select: {min_rate: 0.95}

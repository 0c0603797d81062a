# Tune the paper model's guided settings on the wheeled car in MuJoCo (rear-wheel drive, Ackermann
# steering; configs/batch/guided_mujoco.yaml runs it with pull 1). δ below ~120 ends guided runs in
# collisions (README); the drive's governors hold v0 under v_max at any pull (docs/tune.md). A trial is
# stopped once it cannot reach 90 % of the training seeds (the held-out target is 95 %).
#   mm-mujoco tune configs/tune/paper_wheeled.yaml --out runs/tune_paper_wheeled --workers 2
base: ../paper_guided.yaml
set: {guidance.pull: 1.0}
run: {backend: mujoco, platform: wheeled, wall_limit_s: 300}
search:
  gains.delta: {low: 120, high: 800, log: true}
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
prune: {rung: 5, min_rate: 0.9}
select: {min_rate: 0.95}

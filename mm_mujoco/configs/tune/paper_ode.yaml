# Tune the paper model's guided settings in the ideal (ODE) backend: δ, pull, stretch, look-ahead,
# waypoint spacing and the final leg's recovery, over Table II layouts 0-19; the chosen setting is
# evaluated on layouts 1000-1099, which no trial sees.
#   mm-mujoco tune configs/tune/paper_ode.yaml --out runs/tune_paper_ode --workers 2
base: ../paper_guided.yaml
# a run that crawls (small δ, high pull: 1000 solver steps in < 0.1 s of simulated time, where the
# bundled runs take >= 0.78 s) ends as `crawled`, a failure: the trial is infeasible, and pruned at it
set: {sim.max_step_rate: 10000}
run: {backend: ode, wall_limit_s: 600}   # a backstop only (a run crawling just below the rate)
search:
  gains.delta: {low: 50, high: 1000, log: true}
  guidance.pull: {low: 1.0, high: 8.0}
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
prune: {rung: 5, min_rate: 0.75}   # after every 5 seeds: a failed run, or no way to 75 %, ends the trial
select: {min_rate: 0.95}

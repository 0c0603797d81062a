# Guided against faithful LbCS: the 100 Table II layouts of paper_seeds.yaml, each run
# with the paper's controller (guidance.mode: none) and with route guidance (mode: route).
# The summary puts both arrival rates side by side with their 95 % Wilson intervals. Both halves
# run with paper_guided.yaml's t_max of 1500 s (a faithful stall is detected long before).
#   mm-mujoco batch configs/batch/guided_vs_faithful.yaml --out runs/guided_vs_faithful --workers 2
base: ../paper_guided.yaml
sweep:
  obstacles.random.seed: {range: [0, 100]}
  guidance.mode: [none, route]
run:
  backend: ode
  wall_limit_s: 900

# The paper's controller for n = 1..5 links (0.8 m each), over 10 random Table II layouts each.
# The per-link lists change length with n, so they move together (zip).
#   mm-mujoco batch configs/batch/links.yaml --out runs/links --workers 2
base: ../paper_3mm.yaml
sweep:
  robot.links:
    - [0.8]
    - [0.8, 0.8]
    - [0.8, 0.8, 0.8]
    - [0.8, 0.8, 0.8, 0.8]
    - [0.8, 0.8, 0.8, 0.8, 0.8]
  robot.limits.omega_max:
    - [1.0]
    - [1.0, 1.0]
    - [1.0, 1.0, 1.0]
    - [1.0, 1.0, 1.0, 1.0]
    - [1.0, 1.0, 1.0, 1.0, 1.0]
  # θ0 = 0, θ1 = π/3, θ2..θn = −π/4 (as in Table II for n = 3)
  initial.theta:
    - [0.0, 1.0471975511965976]
    - [0.0, 1.0471975511965976, -0.7853981633974483]
    - [0.0, 1.0471975511965976, -0.7853981633974483, -0.7853981633974483]
    - [0.0, 1.0471975511965976, -0.7853981633974483, -0.7853981633974483, -0.7853981633974483]
    - [0.0, 1.0471975511965976, -0.7853981633974483, -0.7853981633974483, -0.7853981633974483, -0.7853981633974483]
  initial.omega:
    - [0.05, 0.05]
    - [0.05, 0.05, 0.05]
    - [0.05, 0.05, 0.05, 0.05]
    - [0.05, 0.05, 0.05, 0.05, 0.05]
    - [0.05, 0.05, 0.05, 0.05, 0.05, 0.05]
  obstacles.random.seed: {range: [0, 10]}
zip:
  - [robot.links, robot.limits.omega_max, initial.theta, initial.omega]
run:
  backend: ode
  wall_limit_s: 300

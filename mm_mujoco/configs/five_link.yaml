# A 5-link mobile manipulator (links of 0.6 m) among 12 random ellipses and 12 random rods.
# Seed 1 arrives in the ODE model (at rest in the target at t = 72.1 s).
robot:
  links: [0.6, 0.6, 0.6, 0.6, 0.6]
  platform: {length: 1.8, width: 0.8}
  clearance: {eps1: 0.1, eps2: 0.1, eps3: 0.2}
  limits: {v_max: 5.0, omega_max: [1.0, 1.0, 1.0, 1.0, 1.0], phi_max: 1.2217304763960306}
initial: {ee: [5.0, 5.0], theta: [0.0, 1.0471975511965976, -0.6, -0.6, -0.6, -0.6], v0: 1.0, omega: [0.05, 0.05, 0.05, 0.05, 0.05, 0.05]}
target: {center: [49.0, 45.0], radius: 0.5}
workspace: {width: 50.0, height: 50.0}
obstacles:
  random: {seed: 1, ellipses: 12, rods: 12}
gains: {alpha: 1.0, xi: 0.5, beta: 2.5, delta: 500.0}
sim: {t_max: 600.0}

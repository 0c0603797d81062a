# The car model on the paper's scenario (Table II) with route guidance: an intermediate leg pulled up
# to 2× (car_guided.yaml has no pull) at the paper's δ 500; everything else as car_guided.yaml. The ODE
# study (configs/tune/car_ode.yaml) chose δ 250, which collided on the wheeled car in 10 of layouts
# 1000-1099; δ 500 keeps the car's start soft (docs/tune.md#tuned-configs).
#   mm-mujoco run configs/tuned_car.yaml --out runs/tuned_car
# Fresh layouts 2000-2099: wheeled 92/100 at a median of 234.5 s (one collision), 0.57× car_guided.yaml
# on the 88 layouts it was run on; ODE 93/100 at 235.3 s.
robot:
  links: [0.8, 0.8, 0.8]
  platform: {length: 1.8, width: 0.8}
  clearance: {eps1: 0.1, eps2: 0.1, eps3: 0.2}
  limits: {v_max: 5.0, omega_max: [1.0, 1.0, 1.0], phi_max: 1.2217304763960306}
  model: car
  car:
    steer_limit: 0.95      # φ_s / φ_max: the servo's authority, below the lock
    steer_rate: 4.0        # [rad/s] ω_φ, the steering rate limit
    steer_tau: 0.25        # [s] τ, the servo's time constant
    steer_gain: 3.0        # k in φ_des = −σ φ_s tanh(k G_w / N)
    gear_gain: 3.0         # k_s of the gear's Schmitt trigger
    gear_hysteresis: 0.3333333333333333   # b_h
    gear_tau: 0.5          # [s] τ_s
    eps: 0.05              # floor of N = |G_v| + |G_w| + eps |ee − p|
# initial.omega (ω1..ωn, the car has no ω0), phi (0) and gear (1, forward) take their defaults, so a
# batch can sweep robot.model over paper and car from this file
initial: {ee: [5.0, 5.0], theta: [0.0, 1.0471975511965976, -0.7853981633974483, -0.7853981633974483], v0: 1.0}
target: {center: [49.0, 45.0], radius: 0.5}
workspace: {width: 50.0, height: 50.0}
obstacles:
  random: {seed: 0, ellipses: 20, rods: 20}
gains: {alpha: 1.0, xi: 0.5, beta: 2.5, delta: 500.0}
sim: {t_max: 1500.0}
guidance:
  mode: route
  grid: 0.25
  margin: 0.75
  spacing: 3.0
  switch_radius: 1.5
  lookahead: 0.0
  on_stall: skip
  pull: 2.0            # an intermediate leg drives as fast as the target would from its start, up to this many times

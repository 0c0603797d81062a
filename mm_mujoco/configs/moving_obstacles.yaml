# Moving obstacles (docs/moving_obstacles.md): the guided Table II scenario (paper_guided.yaml,
# layout seed 0) with a quarter of its ellipses and rods moving straight at 0.1-0.3 m/s and
# reflecting at the walls, plus one ellipse circling and turning and one rod on a looped path.
#   mm-mujoco run configs/moving_obstacles.yaml --out runs/moving_obstacles
robot:
  links: [0.8, 0.8, 0.8]
  platform: {length: 1.8, width: 0.8}
  clearance: {eps1: 0.1, eps2: 0.1, eps3: 0.2}
  limits: {v_max: 5.0, omega_max: [1.0, 1.0, 1.0], phi_max: 1.2217304763960306}
initial: {ee: [5.0, 5.0], theta: [0.0, 1.0471975511965976, -0.7853981633974483, -0.7853981633974483], v0: 1.0, omega: [0.05, 0.05, 0.05, 0.05]}
target: {center: [49.0, 45.0], radius: 0.5}
workspace: {width: 50.0, height: 50.0}
obstacles:
  ellipses:
  - {center: [30.0, 34.0], axes: [1.5, 0.8], angle: 0.0, motion: {type: circle, center: [27.0, 34.0], omega: 0.1, spin: 0.2}}
  rods:
  - {start: [38.0, 40.0], end: [40.0, 41.0], motion: {type: path, waypoints: [[36.0, 30.0], [42.0, 33.0]], speed: 0.3}}
  random:
    seed: 0
    ellipses: 20
    rods: 20
    moving: {fraction: 0.25, speed: [0.1, 0.3]}   # round(0.25 × 40) = 10 of the drawn obstacles
  compensation: none   # none | cancel: brake along ν to cancel a rising ∂L/∂t
gains: {alpha: 1.0, xi: 0.5, beta: 2.5, delta: 500.0}
sim: {t_max: 1500.0}
guidance: {mode: route, grid: 0.25, margin: 0.75, spacing: 3.0, switch_radius: 1.5, lookahead: 15.0,
           stretch: 2.5, patience: 120.0, pull: 4.0, on_stall: detour}

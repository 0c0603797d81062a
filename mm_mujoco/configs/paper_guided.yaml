# The paper's scenario (Table II) with route guidance: layout seed 0, where the paper's
# controller stalls ~49 m short of the target and the guided one arrives.
#   mm-mujoco run configs/paper_guided.yaml --out runs/paper_guided
# t_max is 1500 s, not the paper's 600 s. In the ODE, seeds 0-99 arrived by 376 s with these
# settings, but by 853 s with waypoint hand-over alone. The wheeled car, which runs with pull 1
# (configs/batch/guided_mujoco.yaml), arrives later still. The paper's t_max must not turn a slow
# arrival into a timeout.
# stretch/patience/pull/detour: see the README's route-guidance section (measured over seeds 0-99).
robot:
  links: [0.8, 0.8, 0.8]
  platform: {length: 1.8, width: 0.8}
  clearance: {eps1: 0.1, eps2: 0.1, eps3: 0.2}
  limits: {v_max: 5.0, omega_max: [1.0, 1.0, 1.0], phi_max: 1.2217304763960306}
initial: {ee: [5.0, 5.0], theta: [0.0, 1.0471975511965976, -0.7853981633974483, -0.7853981633974483], v0: 1.0, omega: [0.05, 0.05, 0.05, 0.05]}
target: {center: [49.0, 45.0], radius: 0.5}
workspace: {width: 50.0, height: 50.0}
obstacles:
  random: {seed: 0, ellipses: 20, rods: 20}
gains: {alpha: 1.0, xi: 0.5, beta: 2.5, delta: 500.0}
sim: {t_max: 1500.0}
guidance:
  mode: route          # none | route
  grid: 0.25           # [m] cell of the planning grid
  margin: 0.75         # [m] obstacles inflated by the platform's protective radius r0 plus this
  spacing: 3.0         # [m] a waypoint every this much arc length along the route
  switch_radius: 1.5   # [m] an intermediate target is handed over when |ee − p_j| is below this
  lookahead: 15.0      # [m] also hand over to a next waypoint in clear sight this close (0: off)
  stretch: 2.5         # [m] an intermediate leg aims up to this far past its waypoint, in clear sight (0: at it)
  patience: 120.0      # [s] an intermediate leg with no progress this long counts as stalled (0: off)
  pull: 4.0            # an intermediate leg drives as fast as the target would from its start, up to this many times (1: off)
  on_stall: detour     # a stalled intermediate leg: detour (a clear point ahead of or behind the platform,
                       # then the waypoint again) | skip (to the next waypoint) | stop (the run ends stalled)

# The paper's scenario (Table II) with route guidance, tuned for the wheeled car in MuJoCo
# (mm-mujoco tune configs/tune/paper_wheeled.yaml, docs/tune.md#tuned-configs): a higher pull with
# a slightly stiffer δ, waypoints closer and handed over later, and a final-leg patience of 30 s.
#   mm-mujoco run configs/tuned_guided.yaml --backend mujoco --out runs/tuned_guided
# Held-out layouts 1000-1099 (docs/tune.md): wheeled 95/100 at a median of 146.8 s, no contact,
# collision or violation, against 87/100 at 216.5 s for paper_guided.yaml with pull 1 (0.678x);
# in the ODE (--backend ode) 99/100 at 144.9 s. The final-leg recovery was chosen from those layouts'
# misses; on fresh layouts 2000-2099, wheeled: 94/100 at 144.8 s, one RO crossing (no contact).
mujoco: {platform: wheeled}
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
gains: {alpha: 1.0, xi: 0.5, beta: 2.5, delta: 610.0}
sim: {t_max: 1500.0}
guidance:
  mode: route          # none | route
  grid: 0.25           # [m] cell of the planning grid
  margin: 0.75         # [m] obstacles inflated by the platform's protective radius r0 plus this
  spacing: 2.0         # [m] a waypoint every this much arc length along the route
  switch_radius: 1.5   # [m] an intermediate target is handed over when |ee − p_j| is below this
  lookahead: 5.7       # [m] also hand over to a next waypoint in clear sight this close (0: off)
  stretch: 1.3         # [m] an intermediate leg aims up to this far past its waypoint, in clear sight (0: at it)
  patience: 120.0      # [s] an intermediate leg with no progress this long counts as stalled (0: off)
  pull: 3.9            # an intermediate leg drives as fast as the target would from its start, up to this many times (1: off)
  on_stall: detour     # a stalled intermediate leg: detour (a clear point ahead of or behind the platform,
                       # then the waypoint again) | skip (to the next waypoint) | stop (the run ends stalled)
  final_patience: 30.0 # [s] a final leg with no new low in its distance this long recovers (docs/tune.md)
  final_recovery: reapproach # back off, then in again on a clear line (detour: a point 3 m off; replan)

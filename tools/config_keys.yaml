# The unit and meaning of every scenario config key, for the generated configuration reference
# (tools/gen_config_reference.py; the keys, defaults and allowed values come from the code).
# A key the loader allows but this file lacks fails tests/test_docs.py; so does a key listed here
# that the loader no longer allows.

robot.links: {unit: m, meaning: "ℓ1..ℓn, the link lengths; n = the number of links"}
robot.platform.length: {unit: m, meaning: "ℓ0, the platform length (rear axle to front axle)"}
robot.platform.width: {unit: m, meaning: "b0, the platform width"}
robot.clearance.eps1: {unit: m, meaning: "ε1, clearance along the platform's length: r0 = ½√((ℓ0+2ε1)² + (b0+2ε2)²)"}
robot.clearance.eps2: {unit: m, meaning: "ε2, clearance across the platform's width (in r0)"}
robot.clearance.eps3: {unit: m, meaning: "ε3, added to the last link's protective radius: rn = ℓn/2 + ε3"}
robot.limits.v_max: {unit: m/s, meaning: "bound on |v0|, the platform speed (a U avoidance function)"}
robot.limits.omega_max: {unit: rad/s, meaning: "bounds on |ω1|..|ωn|, one per link (ω0's bound follows from v_max and φ_max)"}
robot.limits.phi_max: {unit: rad, meaning: "the steering lock φ_max (default 7π/18)"}
robot.model: {unit: "", meaning: "the kinematic model: `paper` (independent yaw rate ω0) or `car` (yaw rate v0 tan φ/ℓ0); see [The car model](car-model.md)"}
robot.car.steer_limit: {unit: "", meaning: "car model: φ_s = steer_limit·φ_max, the servo's target range"}
robot.car.steer_rate: {unit: rad/s, meaning: "car model: ω_φ, the steering servo's rate limit"}
robot.car.steer_tau: {unit: s, meaning: "car model: τ, the steering servo's time constant"}
robot.car.steer_gain: {unit: "", meaning: "car model: k in φ_des = −σ φ_s tanh(k G_w/N)"}
robot.car.gear_gain: {unit: "", meaning: "car model: k_s of the gear's Schmitt trigger"}
robot.car.gear_hysteresis: {unit: "", meaning: "car model: b_h, the gear's switching threshold on G_v/N"}
robot.car.gear_tau: {unit: s, meaning: "car model: τ_s, the gear's time constant"}
robot.car.eps: {unit: "1/m", meaning: "car model: N = |G_v| + |G_w| + eps·|ee − p|, the floor that lets a stall come to rest"}

initial.ee: {unit: m, meaning: "the end-effector's start (x, y)"}
initial.theta: {unit: rad, meaning: "θ0..θn: the platform heading, then each link's angle relative to the previous body (default 0, π/3, −π/4, −π/4)"}
initial.v0: {unit: m/s, meaning: "the platform's start speed"}
initial.omega: {unit: rad/s, meaning: "ω0..ωn (paper model) or ω1..ωn (car model)"}
initial.phi: {unit: rad, meaning: "car model only: the start steering angle"}
initial.gear: {unit: "", meaning: "car model only: the start gear σ (1 forward, −1 reverse)"}

target.center: {unit: m, meaning: "the target p"}
target.radius: {unit: m, meaning: "the target disc: `reached` once the end-effector is at rest inside it"}

workspace.width: {unit: m, meaning: "η1, the walls at x = 0 and x = width"}
workspace.height: {unit: m, meaning: "η2, the walls at y = 0 and y = height"}

obstacles.ellipses[].center: {unit: m, meaning: "an ellipse's centre (x, y)"}
obstacles.ellipses[].axes: {unit: m, meaning: "its semi-axes (A, B)"}
obstacles.ellipses[].angle: {unit: rad, meaning: "its orientation ψ"}
obstacles.ellipses[].gamma: {unit: "", meaning: "γ: a scalar or one per body m = 0..n"}
obstacles.rods[].start: {unit: m, meaning: "a rod's first end (a1, b1)"}
obstacles.rods[].end: {unit: m, meaning: "its second end (a2, b2)"}
obstacles.rods[].sigma: {unit: "", meaning: "σ: a scalar or one per body m = 0..n"}
obstacles.random.seed: {unit: "", meaning: "the Table II layout drawn (`numpy.random.default_rng(seed)`); `--seed N` replaces it"}
obstacles.random.ellipses: {unit: "", meaning: "random ellipses to draw"}
obstacles.random.rods: {unit: "", meaning: "random rods to draw"}
obstacles.random.margin: {unit: m, meaning: "a drawn obstacle keeps this far beyond each initial body's protective radius and the target"}
obstacles.random.max_attempts: {unit: "", meaning: "redraws per obstacle before the load fails with `PlacementError` (at most 200 000 in all)"}

gains.alpha: {unit: "", meaning: "α: a scalar or (n+1)×4, per body m: walls left, lower, right, upper"}
gains.xi: {unit: "", meaning: "ξ: a scalar or 2n−1, for S_1..S_{2n−1}"}
gains.beta: {unit: "", meaning: "β: a scalar or n+2, for U_1 (v0), U_2 (ω0), U_3.. (ω1..ωn)"}
gains.delta: {unit: "", meaning: "δ: a scalar or n+2, the convergence gains for v0, ω0, ω1..ωn"}

sim.t_max: {unit: s, meaning: "the run ends as `timeout` here"}
sim.output_dt: {unit: s, meaning: "sampling of the recorded trajectory (a whole number of `mujoco.timestep`s)"}
sim.method: {unit: "", meaning: "the ODE backend's scipy stiff solver"}
sim.rtol: {unit: "", meaning: "the ODE solver's relative tolerance"}
sim.atol: {unit: "", meaning: "the ODE solver's absolute tolerance"}
sim.speed_tol: {unit: "m/s, rad/s", meaning: "reached / stalled: every |ν_r| below this"}
sim.stall_tol: {unit: "", meaning: "stalled: every |G_r/δ_r| below this, outside the target"}
sim.stall_dwell: {unit: s, meaning: "stalled: the stall condition held this long without a break (0: the instantaneous rule)"}
sim.max_step_rate: {unit: 1/s, meaning: "ODE: a run whose last 1000 accepted solver steps advanced less than 1000 / this seconds ends as `crawled` (0: off)"}

mujoco.platform: {unit: "", meaning: "`wheeled` (rear-wheel drive, Ackermann steering, wheel–ground friction) or `ideal` (planar joints, no sideslip held exactly)"}
mujoco.timestep: {unit: s, meaning: "the physics step"}
mujoco.control_every: {unit: "", meaning: "physics steps per controller evaluation"}
mujoco.chassis_mass: {unit: kg, meaning: "the chassis"}
mujoco.link_density: {unit: "kg/m³", meaning: "the arm's capsules"}
mujoco.link_radius: {unit: m, meaning: "the arm's capsules (shortened to stay inside each protective disc)"}
mujoco.wheel_radius: {unit: m, meaning: "sphere wheels"}
mujoco.wheel_mass: {unit: kg, meaning: "each wheel"}
mujoco.friction: {unit: "", meaning: "wheel–ground friction μ"}
mujoco.contact_timeconst: {unit: s, meaning: "the contacts' solref time constant"}
mujoco.wheel_torque_max: {unit: N·m, meaning: "per rear wheel"}
mujoco.drive_time_constant: {unit: s, meaning: "the speed loop's time constant"}
mujoco.steer_rate: {unit: rad/s, meaning: "the steering angle's rate limit (paper model; the car model uses `robot.car.steer_rate`)"}
mujoco.arm_torque_max: {unit: N·m, meaning: "arm joint torque limit (the δ = 500 start demands up to ≈ 3·10⁴ for 0.5 s, then < 10)"}
mujoco.arm_kv: {unit: "N·m·s/rad", meaning: "the arm's velocity-servo gain"}
mujoco.height: {unit: m, meaning: "the arm plane's height"}
mujoco.rod_radius: {unit: m, meaning: "the rods' capsule radius"}

guidance.mode: {unit: "", meaning: "`none`: the paper's controller, bit for bit; `route`: a planned route hands the controller its waypoints ([Route guidance](guidance.md))"}
guidance.grid: {unit: m, meaning: "a cell of the planning grid"}
guidance.margin: {unit: m, meaning: "obstacles are inflated by the platform's protective radius r0 plus this"}
guidance.spacing: {unit: m, meaning: "a waypoint every this much arc length along the route"}
guidance.switch_radius: {unit: m, meaning: "an intermediate target is handed over when |ee − p_j| is below this"}
guidance.lookahead: {unit: m, meaning: "also hand over to a waypoint in clear sight this close (0: off)"}
guidance.stretch: {unit: m, meaning: "an intermediate leg aims up to this far past its waypoint, in clear sight (0: at it)"}
guidance.patience: {unit: s, meaning: "an intermediate leg with no progress this long counts as stalled (0: off)"}
guidance.pull: {unit: "", meaning: "an intermediate leg drives as fast as the target would from its start, up to this many times (1: off)"}
guidance.on_stall: {unit: "", meaning: "a stalled leg: `skip` to the next waypoint, `stop` the run as stalled, or `detour` to a clear point and retry"}
guidance.waypoints: {unit: m, meaning: "the planned route, [x, y] pairs ending at `target.center`; written by the planner into the resolved `scenario.yaml` (route mode only)"}

source.random_seed: {unit: "", meaning: "written into a resolved scenario: the seed its random obstacles came from (for reference)"}

# added with route recovery and moving obstacles
guidance.final_patience: {unit: s, meaning: "a final leg that stalls or makes no progress this long re-approaches the target (0: off; needs mode route); see [Tuning](tune.md)"}
guidance.final_retries: {unit: "", meaning: "re-approaches of the final leg at most, per run (with final_patience > 0)"}
guidance.final_recovery: {unit: "", meaning: "how the final leg re-approaches: `detour` (a clear point, then the target), `replan` (a route planned afresh from the stall) or `reapproach` (back off, then a route to a run-up point and in on a clear line)"}
guidance.replan: {unit: s, meaning: "with moving obstacles: replan the rest of the route every this long around where they are then (0: plan once, on the fixed obstacles); see [Moving obstacles](moving_obstacles.md)"}
guidance.evade.horizon: {unit: s, meaning: "with moving obstacles: how far ahead a contact with a moving obstacle is predicted, and an evasion leg's longest wait is twice this (the block `guidance.evade: {}` turns the evasion on; absent: off); see [Moving obstacles](moving_obstacles.md)"}
guidance.evade.clearance: {unit: m, meaning: "a moving obstacle predicted to come closer than this to a protective disc within the horizon is a threat"}
guidance.evade.every: {unit: s, meaning: "how often the threat is predicted (at most the horizon)"}
guidance.evade.pull: {unit: "", meaning: "an evasion leg's drive δ (of v0) is divided by this (1: the paper's δ)"}
obstacles.compensation: {unit: "", meaning: "moving obstacles: `none` (the paper's controller, obstacles where they are now) or `cancel` (a term that cancels a rising ∂L/∂t where ν allows)"}
obstacles.random.moving.fraction: {unit: "", meaning: "the share of the drawn obstacles that move (straight, reflecting at the walls), in [0, 1]"}
obstacles.random.moving.speed: {unit: m/s, meaning: "[min, max] of their speeds, drawn uniformly from the seed's own motion stream"}
obstacles.ellipses[].motion.type: {unit: "", meaning: "`linear` (straight, reflecting at the walls, or back and forth along `segment`), `circle`, or `path`; see [Moving obstacles](moving_obstacles.md)"}
obstacles.ellipses[].motion.velocity: {unit: m/s, meaning: "linear: the velocity (vx, vy); see [Moving obstacles](moving_obstacles.md)"}
obstacles.ellipses[].motion.segment: {unit: m, meaning: "linear: two points to go back and forth between instead of reflecting at the walls; see [Moving obstacles](moving_obstacles.md)"}
obstacles.ellipses[].motion.center: {unit: m, meaning: "circle: the centre the obstacle circles; see [Moving obstacles](moving_obstacles.md)"}
obstacles.ellipses[].motion.omega: {unit: rad/s, meaning: "circle: the angular speed about the centre; see [Moving obstacles](moving_obstacles.md)"}
obstacles.ellipses[].motion.waypoints: {unit: m, meaning: "path: the points visited in order; see [Moving obstacles](moving_obstacles.md)"}
obstacles.ellipses[].motion.speed: {unit: m/s, meaning: "path: the speed along the path; see [Moving obstacles](moving_obstacles.md)"}
obstacles.ellipses[].motion.loop: {unit: "", meaning: "path: true returns to the first point, false goes back and forth; see [Moving obstacles](moving_obstacles.md)"}
obstacles.ellipses[].motion.spin: {unit: rad/s, meaning: "an ellipse's rotation rate about its centre; see [Moving obstacles](moving_obstacles.md)"}
obstacles.rods[].motion.type: {unit: "", meaning: "`linear` (straight, reflecting at the walls, or back and forth along `segment`), `circle`, or `path`; see [Moving obstacles](moving_obstacles.md)"}
obstacles.rods[].motion.velocity: {unit: m/s, meaning: "linear: the velocity (vx, vy); see [Moving obstacles](moving_obstacles.md)"}
obstacles.rods[].motion.segment: {unit: m, meaning: "linear: two points to go back and forth between instead of reflecting at the walls; see [Moving obstacles](moving_obstacles.md)"}
obstacles.rods[].motion.center: {unit: m, meaning: "circle: the centre the obstacle circles; see [Moving obstacles](moving_obstacles.md)"}
obstacles.rods[].motion.omega: {unit: rad/s, meaning: "circle: the angular speed about the centre; see [Moving obstacles](moving_obstacles.md)"}
obstacles.rods[].motion.waypoints: {unit: m, meaning: "path: the points visited in order; see [Moving obstacles](moving_obstacles.md)"}
obstacles.rods[].motion.speed: {unit: m/s, meaning: "path: the speed along the path; see [Moving obstacles](moving_obstacles.md)"}
obstacles.rods[].motion.loop: {unit: "", meaning: "path: true returns to the first point, false goes back and forth; see [Moving obstacles](moving_obstacles.md)"}
obstacles.rods[].motion.spin: {unit: rad/s, meaning: "an ellipse's rotation rate about its centre; see [Moving obstacles](moving_obstacles.md)"}

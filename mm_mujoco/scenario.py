"""The immutable, fully resolved scenario that every backend, plot and comparison takes.

Only :mod:`mm_mujoco.config.load` builds one (from YAML); :func:`scenario_to_dict` writes it back so that
the written ``scenario.yaml`` reproduces the run bit for bit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from typing import Any, NamedTuple

import numpy as np

from mm_mujoco.errors import ConfigError


class ControlParams(NamedTuple):
    """Arrays the math kernels take, in the shapes they expect (n = number of links).

    lengths: (n+1,) ℓ0..ℓn [m]; radii: (n+1,) r0..rn [m]; target: (2,) [m]; workspace: (2,) η1, η2 [m];
    alpha: (n+1, 4); ell_center (q, 2), ell_axes (q, 2), ell_rotation (q, 2) = (cos ψ, sin ψ)
    (precomputed: the kernels would otherwise take 2(n+1)q trigonometric calls), gamma (n+1, q);
    rod_start (z, 2), rod_end (z, 2), sigma (n+1, z); xi (2n-1,); beta, nu_max, delta: (n+2,).
    """

    lengths: np.ndarray
    radii: np.ndarray
    target: np.ndarray
    workspace: np.ndarray
    alpha: np.ndarray
    ell_center: np.ndarray
    ell_axes: np.ndarray
    ell_rotation: np.ndarray
    gamma: np.ndarray
    rod_start: np.ndarray
    rod_end: np.ndarray
    sigma: np.ndarray
    xi: np.ndarray
    beta: np.ndarray
    nu_max: np.ndarray
    delta: np.ndarray


# Positions in ControlParams, for numba kernels that take its fields as a plain tuple (*params).
# Prefer names: ``p = ControlParams(*params)`` inside a kernel, then ``p.delta`` (controller.py).
LENGTHS_AT = ControlParams._fields.index("lengths")
NU_MAX_AT = ControlParams._fields.index("nu_max")
DELTA_AT = ControlParams._fields.index("delta")


@dataclass(frozen=True, slots=True)
class SimSettings:
    """Integration and outcome-detection settings (``sim:`` in YAML)."""

    t_max: float = 600.0
    output_dt: float = 0.02  # [s] sampling of the written trajectory
    method: str = "LSODA"  # scipy stiff solver: LSODA, BDF or Radau
    rtol: float = 1e-8
    atol: float = 1e-10
    speed_tol: float = 1e-2  # reached/stalled: every |ν_r| below this
    stall_tol: float = 1e-4  # stalled: every |G_r/δ_r| below this, outside the target
    # [s] stalled: ... and held that long without a break (|G/δ| dips below stall_tol while the
    # links still settle, time constant ~26 s; over seeds 0-7 of the paper layout every dip that
    # broke again ended within 20 s). 0 gives the instantaneous rule.
    stall_dwell: float = 20.0
    # [1/s] ODE: a run whose last outcomes.CRAWL_STEPS accepted steps advanced less than
    # CRAWL_STEPS / this ends as crawled (0: off). The bundled runs peak near 1300.
    max_step_rate: float = 0.0


@dataclass(frozen=True, slots=True)
class MujocoSettings:
    """Physical model and closed-loop settings (``mujoco:`` in YAML)."""

    platform: str = "wheeled"  # wheeled | ideal
    timestep: float = 0.002  # [s]
    control_every: int = 1  # physics steps per controller evaluation
    chassis_mass: float = 40.0  # [kg]
    link_density: float = 300.0  # [kg/m^3] of the arm capsules
    link_radius: float = 0.05  # [m] arm capsule radius
    wheel_radius: float = 0.3  # [m]
    wheel_mass: float = 2.0  # [kg] per wheel
    friction: float = 1.0  # wheel-ground sliding friction μ
    contact_timeconst: float = 0.004  # [s] wheel-ground contact stiffness (solref time constant)
    wheel_torque_max: float = 200.0  # [N m] per rear wheel
    drive_time_constant: float = 0.05  # [s] rear-wheel speed feedback
    steer_rate: float = 4.0  # [rad/s] steering-angle rate limit
    # [N m] per arm joint: the start of a Table II run demands up to ~3e4 (δ = 500), < 10 after 0.5 s
    arm_torque_max: float = 50000.0
    arm_kv: float = 20000.0  # [N m s/rad] arm joint velocity servos (wheeled)
    height: float = 0.8  # [m] arm plane height above the ground
    rod_radius: float = 0.1  # [m] rod capsule radius


def steps_per_sample(sim: SimSettings, settings: MujocoSettings) -> int:
    """Physics steps per recorded sample: sim.output_dt must be k mujoco.timesteps (the MuJoCo
    backend records every k-th step); a ConfigError naming ``sim.output_dt`` otherwise."""
    ratio = sim.output_dt / settings.timestep
    steps = round(ratio) if ratio < 2**53 else 0  # a float past 2**53 (or inf) cannot be checked
    if steps < 1 or abs(ratio - steps) > 1e-9 * max(1.0, ratio):
        raise ConfigError(
            f"sim.output_dt: {sim.output_dt:g} must be a whole multiple of mujoco.timestep = "
            f"{settings.timestep:g}"
        )
    return steps


MOTION_TYPES = ("linear", "circle", "path")
COMPENSATION = ("none", "cancel")  # obstacles.compensation (docs/moving_obstacles.md)


@dataclass(frozen=True, slots=True)
class Motion:
    """An obstacle's motion (``motion:`` of an ellipse or rod; :mod:`mm_mujoco.lbcs.motion`).

    ``type`` None: no translation (an ellipse that only turns, ``spin`` ≠ 0). Lengths in metres,
    speeds in m/s, rates in rad/s.
    """

    type: str | None = None  # linear | circle | path
    velocity: tuple[float, float] = (0.0, 0.0)  # linear
    segment: float = 0.0  # linear: back and forth over this length along velocity; 0: walls reflect
    center: tuple[float, float] = (0.0, 0.0)  # circle
    omega: float = 0.0  # circle: angular speed of the reference point about center
    waypoints: tuple[tuple[float, float], ...] = ()  # path (after the start)
    speed: float = 0.0  # path
    loop: bool = True  # path: back to the start (True) or back along the same polyline
    spin: float = 0.0  # ellipse: ψ̇

    def as_dict(self) -> dict[str, Any]:
        """The YAML mapping: the keys of its type (and spin when it turns)."""
        keys = {
            None: (),
            "linear": ("velocity", "segment"),
            "circle": ("center", "omega"),
            "path": ("waypoints", "speed", "loop"),
        }[self.type]
        out: dict[str, Any] = {} if self.type is None else {"type": self.type}
        for key in keys:
            value = getattr(self, key)
            out[key] = (
                [list(map(float, w)) for w in value]
                if key == "waypoints"
                else (list(map(float, value)) if isinstance(value, tuple) else value)
            )
        if self.spin != 0.0:
            out["spin"] = float(self.spin)
        return out

    def peak_speed(self, reference: np.ndarray) -> float:
        """The largest speed of the reference point (starting at ``reference``) [m/s]."""
        if self.type == "linear":
            return math.hypot(*self.velocity)
        if self.type == "circle":
            return abs(self.omega) * math.dist(reference, self.center)
        return self.speed if self.type == "path" else 0.0


def _no_waypoints() -> np.ndarray:
    return np.empty((0, 2))


@dataclass(frozen=True, slots=True)
class EvadeSettings:
    """``guidance.evade`` (moving obstacles, mode route; :mod:`mm_mujoco.guidance.evade`)."""

    horizon: float = 8.0  # [s] how far ahead a contact is predicted (and an evasion leg's longest)
    clearance: float = 0.5  # [m] a predicted clearance below this is a threat
    every: float = 0.5  # [s] how often the prediction is made
    pull: float = 8.0  # an evasion leg's drive δ (of v0) is divided by this (1: the paper's δ)


@dataclass(frozen=True, slots=True)
class GuidanceSettings:
    """Route guidance (``guidance:`` in YAML): which mode, its planner settings, the planned route.

    ``waypoints`` (K, 2) is the recorded route, the last one the target (empty for mode none), so a
    rerun from the resolved scenario never replans. ``planning_time_s`` is known only to the process
    that planned (None after a reload); it is not part of the scenario.
    """

    mode: str = "none"  # none | route (mm_mujoco.guidance.MODES)
    grid: float = 0.25  # [m] cell of the planning grid
    margin: float = 0.75  # [m] obstacles inflated by r0 plus this
    spacing: float = 3.0  # [m] a waypoint every this much arc length
    switch_radius: float = 1.5  # [m] hand-over when |ee − p_j| is below this
    lookahead: float = 0.0  # [m] also hand over to a next waypoint in clear sight this close; 0: off
    stretch: float = 0.0  # [m] an intermediate leg aims this far beyond its waypoint; 0: at it
    patience: float = 0.0  # [s] an intermediate leg with no progress this long counts as stalled; 0: off
    pull: float = 1.0  # an intermediate leg's drive δ (of v0) is divided by up to this; 1: the paper's δ
    on_stall: str = "skip"  # skip | stop | detour
    # [s] the final leg re-approaches the target via a detour point when it stalls or makes no
    # progress this long (the arrival rule stays the paper's); 0: off
    final_patience: float = 0.0
    final_retries: int = 2  # re-approaches of the final leg at most, per run (with final_patience > 0)
    # detour (a clear point, then the target) | replan (a new route from here) | reapproach (back off, a
    # route to a run-up point, in on a clear line)
    final_recovery: str = "detour"
    # [s] with moving obstacles: replan the rest of the route from the current state every this
    # long, around the obstacles where they are then; 0: plan once, on the fixed obstacles
    replan: float = 0.0
    # with moving obstacles: step out of a moving obstacle's predicted path; None: off
    evade: EvadeSettings | None = None
    waypoints: np.ndarray = field(default_factory=_no_waypoints)
    planning_time_s: float | None = field(default=None, compare=False)

    def __post_init__(self) -> None:
        array = np.array(self.waypoints, dtype=float).reshape(-1, 2)
        array.setflags(write=False)
        object.__setattr__(self, "waypoints", array)


@dataclass(frozen=True, slots=True)
class CarSettings:
    """The car model's steering servo and gear (``robot.car:``, used when ``robot.model`` is
    ``car``)."""

    steer_limit: float = 0.95  # φ_s / φ_max: the servo's steering authority, < 1
    steer_rate: float = 4.0  # [rad/s] ω_φ, the steering rate limit
    steer_tau: float = 0.25  # [s] τ, the servo's time constant
    steer_gain: float = 3.0  # k in φ_des = −σ φ_s tanh(k G_w / N)
    gear_gain: float = 3.0  # k_s of the gear's Schmitt trigger, > 1 (two stable states)
    gear_hysteresis: float = 1.0 / 3.0  # b_h: the gear flips when |G_v| / N exceeds ~0.43 b_h
    gear_tau: float = 0.5  # [s] τ_s, the gear's time constant
    eps: float = 0.05  # floor of N = |G_v| + |G_w| + eps |ee − p|


@dataclass(frozen=True, slots=True)
class Scenario:
    """A resolved scenario: robot, initial state, target, workspace, obstacles, gains, settings.

    Angles are in radians, lengths in metres. Arrays are read-only. ``initial_state`` is in the
    kinematic model's state order (``robot.model``), named by ``state_names``: for the paper's
    model x = (x, y, θ0..θn, v0, ω0..ωn) ∈ R^{2n+5} (paper-notes, "State").
    """

    links: np.ndarray  # (n,) ℓ1..ℓn
    platform_length: float  # ℓ0
    platform_width: float  # b0
    eps1: float
    eps2: float
    eps3: float
    v_max: float
    omega_max: np.ndarray  # (n,) ω1max..ωnmax
    phi_max: float  # maximal steering angle
    initial_state: np.ndarray  # (2n+5,)
    target_center: np.ndarray  # (2,)
    target_radius: float
    workspace: np.ndarray  # (2,) η1, η2
    ellipse_center: np.ndarray  # (q, 2)
    ellipse_axes: np.ndarray  # (q, 2) A, B
    ellipse_angle: np.ndarray  # (q,) ψ
    ellipse_gamma: np.ndarray  # (q, n+1) γ per obstacle and body
    rod_start: np.ndarray  # (z, 2)
    rod_end: np.ndarray  # (z, 2)
    rod_sigma: np.ndarray  # (z, n+1) σ per obstacle and body
    alpha: np.ndarray  # (n+1, 4) per body: left, lower, right, upper wall
    xi: np.ndarray  # (2n-1,) S_1..S_{2n-1}
    beta: np.ndarray  # (n+2,) U_1..U_{n+2}
    delta: np.ndarray  # (n+2,) δ for v0, ω0..ωn
    state_names: tuple[str, ...]  # the model's state layout (robot_models: RobotModel.state_names)
    sim: SimSettings = field(default_factory=SimSettings)
    mujoco: MujocoSettings = field(default_factory=MujocoSettings)
    guidance: GuidanceSettings = field(default_factory=GuidanceSettings)
    random_seed: int | None = None  # the Table II seed these obstacles came from (informational)
    model: str = "paper"  # robot.model: the kinematic model (mm_mujoco.robot_models)
    car: CarSettings = field(default_factory=CarSettings)
    # one per ellipse / rod (None: fixed), or empty when every obstacle is fixed
    ellipse_motion: tuple[Motion | None, ...] = ()
    rod_motion: tuple[Motion | None, ...] = ()
    compensation: str = "none"  # obstacles.compensation: none | cancel (docs/moving_obstacles.md)
    params: ControlParams = field(init=False, repr=False, compare=False)
    motion: Any = field(init=False, repr=False, compare=False)  # lbcs.motion.MotionTable or None
    n: int = field(init=False, repr=False, compare=False)  # number of arm links (asked at every solver step)

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name, None)
            if isinstance(value, np.ndarray):
                array = np.array(value, dtype=float)
                array.setflags(write=False)
                object.__setattr__(self, f.name, array)
        object.__setattr__(self, "n", int(self.links.shape[0]))
        object.__setattr__(self, "params", self._control_params())
        moving = any(m is not None for m in (*self.ellipse_motion, *self.rod_motion))
        object.__setattr__(self, "motion", self._motion_table() if moving else None)

    @property
    def moving(self) -> bool:
        """Whether any obstacle moves."""
        return self.motion is not None

    @property
    def obstacle_geometry(self) -> tuple[np.ndarray, ...]:
        """(ellipse centres, angles, rod starts, rod ends) at t = 0, as the motion kernels take them."""
        return (
            self.params.ell_center,
            np.ascontiguousarray(self.ellipse_angle.reshape(-1)),
            self.params.rod_start,
            self.params.rod_end,
        )

    def _motion_table(self) -> Any:
        from mm_mujoco.lbcs.motion import motion_table

        return motion_table(self)

    @property
    def lengths(self) -> np.ndarray:
        """(n+1,) ℓ0, ℓ1..ℓn [m]."""
        return np.concatenate([[self.platform_length], self.links])

    @property
    def radii(self) -> np.ndarray:
        """(n+1,) protective radii r0..rn [m] (paper Sec. III-B)."""
        from mm_mujoco.lbcs.kinematics import protective_radii

        return protective_radii(self.lengths, self.platform_width, self.eps1, self.eps2, self.eps3)

    @property
    def omega0_max(self) -> float:
        """ω0max = v_max/|ρ_min|, ρ_min = ℓ0/tan φ_max (paper Sec. III-C-1, as printed)."""
        return self.v_max * math.tan(self.phi_max) / self.platform_length

    @property
    def nu_max(self) -> np.ndarray:
        """(n+2,) velocity bounds for v0, ω0, ω1..ωn."""
        return np.concatenate([[self.v_max, self.omega0_max], self.omega_max])

    def _control_params(self) -> ControlParams:
        def ro(a: np.ndarray) -> np.ndarray:
            a = np.ascontiguousarray(a, dtype=float)
            a.setflags(write=False)
            return a

        return ControlParams(
            lengths=ro(self.lengths),
            radii=ro(self.radii),
            target=ro(self.target_center),
            workspace=ro(self.workspace),
            alpha=ro(self.alpha),
            ell_center=ro(self.ellipse_center.reshape(-1, 2)),
            ell_axes=ro(self.ellipse_axes.reshape(-1, 2)),
            ell_rotation=ro(
                np.stack([np.cos(self.ellipse_angle), np.sin(self.ellipse_angle)], axis=-1).reshape(-1, 2)
            ),
            gamma=ro(self.ellipse_gamma.reshape(-1, self.n + 1).T),
            rod_start=ro(self.rod_start.reshape(-1, 2)),
            rod_end=ro(self.rod_end.reshape(-1, 2)),
            sigma=ro(self.rod_sigma.reshape(-1, self.n + 1).T),
            xi=ro(self.xi),
            beta=ro(self.beta),
            nu_max=ro(self.nu_max),
            delta=ro(self.delta),
        )

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Scenario):
            return NotImplemented
        return scenario_to_dict(self) == scenario_to_dict(other)

    __hash__ = None  # type: ignore[assignment]


def _floats(a: np.ndarray) -> Any:
    return np.asarray(a, dtype=float).tolist()


def settings_dict(settings: Any) -> dict[str, Any]:
    """A settings dataclass (SimSettings, MujocoSettings) as its YAML mapping."""
    return {f.name: getattr(settings, f.name) for f in fields(settings)}


def initial_dict(sc: Scenario) -> dict[str, Any]:
    """The ``initial:`` mapping, read off ``initial_state`` by ``state_names``: ``ee`` (x, y),
    ``theta`` and ``omega`` (every thetak, omegak), ``v0``, and any other state by its name."""
    values = dict(zip(sc.state_names, sc.initial_state.tolist(), strict=True))
    out: dict[str, Any] = {"ee": [values.pop("x"), values.pop("y")]}
    out["theta"] = [values.pop(k) for k in sc.state_names if k.startswith("theta")]
    out["v0"] = values.pop("v0")
    out["omega"] = [values.pop(k) for k in sc.state_names if k.startswith("omega")]
    out.update(values)
    return out


def guidance_dict(guidance: GuidanceSettings) -> dict[str, Any]:
    """``guidance:`` as written to the resolved YAML (the route as a list of [x, y])."""
    out = settings_dict(guidance)
    out.pop("planning_time_s")
    if guidance.replan == 0.0:  # written only when set: a fixed scenario's YAML stays as it was
        out.pop("replan")
    if guidance.evade is None:  # written only when set, as replan
        out.pop("evade")
    else:
        out["evade"] = settings_dict(guidance.evade)
    out["waypoints"] = _floats(guidance.waypoints)
    return out


def _motion_entry(motions: tuple[Motion | None, ...], i: int) -> dict[str, Any]:
    """``{"motion": ...}`` for a moving obstacle, nothing for a fixed one."""
    motion = motions[i] if i < len(motions) else None
    return {} if motion is None else {"motion": motion.as_dict()}


def scenario_to_dict(sc: Scenario) -> dict[str, Any]:
    """The resolved YAML mapping: explicit obstacles, full gain lists, no ``random`` block."""
    out: dict[str, Any] = {
        "robot": {
            "links": _floats(sc.links),
            "platform": {"length": float(sc.platform_length), "width": float(sc.platform_width)},
            "clearance": {"eps1": float(sc.eps1), "eps2": float(sc.eps2), "eps3": float(sc.eps3)},
            "limits": {
                "v_max": float(sc.v_max),
                "omega_max": _floats(sc.omega_max),
                "phi_max": float(sc.phi_max),
            },
        },
        "initial": initial_dict(sc),
        "target": {"center": _floats(sc.target_center), "radius": float(sc.target_radius)},
        "workspace": {"width": float(sc.workspace[0]), "height": float(sc.workspace[1])},
        "obstacles": {
            "ellipses": [
                {
                    "center": _floats(sc.ellipse_center[i]),
                    "axes": _floats(sc.ellipse_axes[i]),
                    "angle": float(sc.ellipse_angle[i]),
                    "gamma": _floats(sc.ellipse_gamma[i]),
                    **_motion_entry(sc.ellipse_motion, i),
                }
                for i in range(sc.ellipse_center.shape[0])
            ],
            "rods": [
                {
                    "start": _floats(sc.rod_start[i]),
                    "end": _floats(sc.rod_end[i]),
                    "sigma": _floats(sc.rod_sigma[i]),
                    **_motion_entry(sc.rod_motion, i),
                }
                for i in range(sc.rod_start.shape[0])
            ],
        },
        "gains": {
            "alpha": _floats(sc.alpha),
            "xi": _floats(sc.xi),
            "beta": _floats(sc.beta),
            "delta": _floats(sc.delta),
        },
        "sim": settings_dict(sc.sim),
        "mujoco": settings_dict(sc.mujoco),
        "guidance": guidance_dict(sc.guidance),
    }
    if sc.compensation != "none":  # written only when set: a fixed scenario's YAML stays as it was
        out["obstacles"]["compensation"] = sc.compensation
    if sc.model != "paper":
        # only a non-default model is written, so the paper model's scenario.yaml stays as it was
        out["robot"].update(model=sc.model, car=settings_dict(sc.car))
    if sc.random_seed is not None:
        out["source"] = {"random_seed": int(sc.random_seed)}
    return out

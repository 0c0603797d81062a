"""The car model: L, its gradient, the identity dL/dt = −Σδν² for any steering and gear,
B_car's kinematics on its own, the steering servo and gear laws, the at-rest rule, ``robot.car:``."""

import math
from types import SimpleNamespace

import numpy as np
import pytest
from helpers import central_gradient, chain_config, random_legal_states
from reference import body_centres as reference_centres
from reference import lyapunov as reference_lyapunov
from scipy import integrate

import mm_mujoco as mm
from mm_mujoco.config.load import domain_violations
from mm_mujoco.errors import ConfigError, DomainError, UnknownKeyError
from mm_mujoco.lbcs import controller
from mm_mujoco.lbcs.kinematics import input_matrix
from mm_mujoco.robot_models import CarModel, PaperModel, get_model, model_names, model_of
from mm_mujoco.robot_models.car import car_input_matrix, car_params, steer_gear_rates

CAR = get_model("car")


def car_config(n: int, **extra):
    raw = chain_config(n, **extra)
    raw["robot"]["model"] = "car"
    raw["initial"]["omega"] = [0.05] * n
    return raw


@pytest.fixture(scope="module", params=[1, 3], ids=lambda n: f"n{n}")
def car_cluttered(request):
    n = request.param
    return mm.load_scenario(car_config(n, obstacles={"random": {"seed": 3, "ellipses": 20, "rods": 20}}))


def reference_car_L(sc, state):
    """The reference L of the paper on (q, ν) with ω0's entries (index 1) dropped by hand."""
    p = sc.params
    keep = [0] + list(range(2, sc.n + 2))
    reduced = p._replace(beta=p.beta[keep], nu_max=p.nu_max[keep], delta=p.delta[keep])
    view = SimpleNamespace(n=sc.n, params=reduced, ellipse_angle=sc.ellipse_angle)
    return reference_lyapunov(view, state[:-2])


def test_registry_names_the_models_and_paper_is_the_default():
    assert model_names() == ("paper", "car")
    assert isinstance(get_model("paper"), PaperModel) and isinstance(CAR, CarModel)
    assert mm.load_scenario().model == "paper"
    with pytest.raises(ConfigError, match="robot.model"):
        get_model("truck")


def test_paper_model_runs_today_s_kernels_bit_for_bit(paper_scenario):
    model = model_of(paper_scenario)
    args = model.kernel_args(paper_scenario)
    x = paper_scenario.initial_state
    np.testing.assert_array_equal(model.rhs(args, x), controller.closed_loop_rhs(paper_scenario.params, x))
    np.testing.assert_array_equal(model.evaluate(args, x).u, controller.control(paper_scenario.params, x))


def test_car_L_is_the_paper_L_without_omega0_and_ignores_phi_and_gear(car_cluttered):
    args = CAR.kernel_args(car_cluttered)
    for x in random_legal_states(car_cluttered, 10):
        value = CAR.evaluate(args, x).L
        assert value == pytest.approx(float(reference_car_L(car_cluttered, x)), rel=1e-11)
        moved = x.copy()
        moved[-2:] = [0.3, -0.7]
        assert CAR.evaluate(args, moved).L == value


def test_car_gradient_matches_central_differences(car_cluttered):
    """∂L/∂x against central differences of the long-double reference (as for the paper model)."""
    args = CAR.kernel_args(car_cluttered)
    for x in random_legal_states(car_cluttered, 15, seed=1):
        grad = CAR.gradient(args, x)
        fd = central_gradient(lambda s: reference_car_L(car_cluttered, s), x)
        np.testing.assert_allclose(grad, fd, rtol=1e-5, atol=1e-6 * np.abs(grad).max())


def _rate_along(sc, x, xdot):
    """dL/dt along ẋ by a 4th-order central difference of the long-double reference L."""
    xl = x.astype(np.longdouble)
    h = np.longdouble(min(1e-9, 1e-5 / float(np.abs(xdot).max())))
    step = h * xdot.astype(np.longdouble)
    along = [reference_car_L(sc, xl + s * step) for s in (2, 1, -1, -2)]
    return float((-along[0] + 8 * along[1] - 8 * along[2] + along[3]) / 12 / h)


def test_lyapunov_rate_is_minus_sum_delta_nu_squared_for_any_steering_and_gear(car_cluttered):
    """dL/dt = −Σ δ_r ν_r² at random (q, ν, φ, σ), along the closed loop's ẋ and along the same
    ẋ with φ̇, σ̇ replaced by arbitrary values (tolerance as in test_controller)."""
    sc = car_cluttered
    n = sc.n
    args = CAR.kernel_args(sc)
    rng = np.random.default_rng(7)
    for x in random_legal_states(sc, 15, seed=2):
        expected = -np.sum(CAR.delta(args) * x[n + 3 : -2] ** 2)
        xdot = CAR.rhs(args, x)
        for rates in (xdot[-2:], rng.uniform(-5, 5, 2)):
            xdot[-2:] = rates
            terms = np.sum(np.abs(CAR.gradient(args, x) * xdot))
            rate = _rate_along(sc, x, xdot)
            assert abs(rate - expected) <= 1e-6 * abs(expected) + 1e-7 * terms, (rate, expected)
        assert CAR.evaluate(args, x).Ldot == pytest.approx(expected, rel=1e-9)


def test_L_decreases_by_the_dissipation_under_a_prescribed_steering_trajectory():
    """Integrate (q, ν) with φ(t) = 0.9 φ_max sin(3t) imposed from outside (not the servo):
    L(t) − L(0) = −∫ Σ δ ν² dt, since the identity holds for any steering."""
    sc = mm.load_scenario(car_config(2))
    n = sc.n
    args = CAR.kernel_args(sc)
    delta = CAR.delta(args)

    def rhs(t, z):
        x = np.concatenate([z[:-1], [0.9 * sc.phi_max * math.sin(3 * t), 1.0]])
        xdot = CAR.rhs(args, x)
        return np.concatenate([xdot[:-2], [np.sum(delta * x[n + 3 : -2] ** 2)]])

    z0 = np.concatenate([sc.initial_state[:-2], [0.0]])
    sol = integrate.solve_ivp(rhs, (0, 2.0), z0, method="LSODA", rtol=1e-10, atol=1e-12, dense_output=True)
    assert sol.success
    for t in (0.5, 1.0, 2.0):
        z = sol.sol(t)
        x = np.concatenate([z[:-1], [0.9 * sc.phi_max * math.sin(3 * t), 1.0]])
        change = CAR.evaluate(args, x).L - CAR.evaluate(args, sc.initial_state).L
        assert change == pytest.approx(-z[-1], rel=1e-5)
        assert change < 0


def _axle_velocities(q, qdot, lengths, h=1e-6):
    """Rear- and front-axle velocities along q̇ (central differences of the reference geometry)."""

    def axles(qq):
        heading = np.array([math.cos(qq[2]), math.sin(qq[2])])
        rear = reference_centres(qq, lengths)[0] - 0.5 * lengths[0] * heading
        return rear, rear + lengths[0] * heading

    plus, minus = axles(q + h * qdot), axles(q - h * qdot)
    return [(p - m) / (2 * h) for p, m in zip(plus, minus, strict=True)]


def _kinematic_errors(b_matrix, sc, x):
    """|rear velocity − v0 e(θ0)| and |front velocity · n(θ0 + φ)| along q̇ = B ν [m/s]."""
    n3 = sc.n + 3
    q, nu, phi = x[:n3], x[n3:-2], x[-2]
    rear_v, front_v = _axle_velocities(q, b_matrix @ nu, sc.params.lengths)
    th = q[2]
    along = nu[0] * np.array([math.cos(th), math.sin(th)])
    sideways = np.array([-math.sin(th + phi), math.cos(th + phi)])
    return np.linalg.norm(rear_v - along), abs(front_v @ sideways)


def test_B_car_rolls_both_axles_without_sideslip_and_a_wrong_B_fails(car_cluttered):
    """Along q̇ = B_car ν the rear axle moves along the heading at v0 and the front axle has no
    velocity across its steered wheels; the B that drops κ c0 (the yaw's effect on ee) fails."""
    sc = car_cluttered
    n3 = sc.n + 3
    lengths = sc.params.lengths
    args = CAR.kernel_args(sc)
    wrong_errors = []
    for x in random_legal_states(sc, 10, seed=4):
        b_car = car_input_matrix(x[:n3], x[-2], lengths)
        rear, front = _kinematic_errors(b_car, sc, x)
        assert rear < 1e-7 and front < 1e-7
        np.testing.assert_allclose(CAR.rhs(args, x)[:n3], b_car @ x[n3:-2], rtol=1e-14, atol=1e-14)
        wrong = np.delete(input_matrix(x[:n3], lengths), 1, axis=1)
        wrong[2, 0] += math.tan(x[-2]) / lengths[0]
        wrong_errors.append(max(_kinematic_errors(wrong, sc, x)))
    assert max(wrong_errors) > 0.5


def _rates(car, phi, sigma, bias, turn=0.0):
    """(φ̇, σ̇) with G normalised by hand: b = G_v/N = bias, G_w/N = turn."""
    g_v, g_w = bias, turn
    floor = 1.0 - abs(bias) - abs(turn)
    return steer_gear_rates(phi, sigma, g_v, g_w, floor, np.array(car))


def test_steering_servo_is_rate_limited_and_stays_within_its_authority():
    sc = mm.load_scenario(car_config(1))
    car = car_params(sc)
    rng = np.random.default_rng(0)
    phi = 0.0
    for _ in range(20000):
        g_w = rng.normal() * 10 ** rng.uniform(-6, 4)
        g_v = rng.normal() * 10 ** rng.uniform(-6, 4)
        sigma = rng.uniform(-1, 1)
        phi_dot, _ = steer_gear_rates(phi, sigma, g_v, g_w, 1e-3, np.array(car))
        assert abs(phi_dot) <= car.steer_rate
        phi += 0.01 * phi_dot
        assert abs(phi) <= car.phi_s < sc.phi_max
    # it turns so that κ G_w reinforces the drive: forward (σ > 0) with G_w < 0 steers φ > 0
    assert _rates(car, 0.0, 0.99, -0.3, -0.5)[0] > 0 and _rates(car, 0.0, -0.99, 0.3, -0.5)[0] < 0


def _sweep_gear(car, biases, sigma, dt=2e-3, settle=10000):
    """Hold each bias 20 s (20 τ_s: the passage is slow just past a threshold); σ after each."""
    out = []
    for b in biases:
        for _ in range(settle):
            sigma += dt * _rates(car, 0.0, sigma, b)[1]
            assert -1.0 < sigma < 1.0
        out.append(sigma)
    return np.array(out)


def test_gear_is_a_schmitt_trigger_with_the_predicted_thresholds():
    """σ is bistable: it flips forward→reverse only above b* and back only below −b*, with
    b* = b_h (s − atanh(s)/k_s), s = √(1 − 1/k_s) (where the stable branch meets the unstable one)."""
    sc = mm.load_scenario(car_config(1))
    car = car_params(sc)
    s = math.sqrt(1 - 1 / car.gear_gain)
    b_star = car.gear_hysteresis * (s - math.atanh(s) / car.gear_gain)
    up = np.linspace(-0.5, 0.5, 41)
    rising = _sweep_gear(car, up, sigma=0.99)  # starts forward: b < 0 pushes σ to +1
    falling = _sweep_gear(car, up[::-1], sigma=rising[-1])
    flip_up = up[np.argmax(rising < 0)]
    flip_down = up[::-1][np.argmax(falling > 0)]
    step = up[1] - up[0]
    assert b_star < flip_up <= b_star + step
    assert -b_star - step <= flip_down < -b_star
    inside = np.abs(up) < b_star - step
    # memory: inside the band σ keeps the sign it came with
    assert np.all(rising[inside] > 0.5) and np.all(falling[::-1][inside] < -0.5)


def test_the_floor_makes_the_steering_and_gear_continuous_where_G_vanishes():
    """G_v, G_w → 0 along a ray: with the floor, φ_des and b → 0 (the car comes to rest)."""
    sc = mm.load_scenario(car_config(1))
    car = car_params(sc)
    floor = car.eps * 10.0  # 10 m from the target
    for scale in (1e-2, 1e-4, 1e-6):
        phi_dot, sigma_dot = steer_gear_rates(0.0, 0.99, -scale, 2 * scale, floor, np.array(car))
        assert abs(phi_dot) < 100 * scale and abs(sigma_dot) < 0.05


def test_stalled_also_needs_the_steering_and_the_gear_at_rest():
    """With G/δ small (stall_tol huge here), stalled holds only once φ̇ and σ̇ are ≈ 0."""
    sc = mm.load_scenario(car_config(2, sim={"stall_tol": 1e12}))
    args = CAR.kernel_args(sc)
    x = sc.initial_state.copy()
    x[sc.n + 3 : -2] = 0.0
    x[-2] = -0.5
    assert not CAR.stalled(sc, args, x)
    for _ in range(4000):  # the servo and the gear settle with q and ν frozen
        x[-2:] += 2e-3 * CAR.rhs(args, x)[-2:]
    assert CAR.stalled(sc, args, x)


def test_car_config_round_trips_and_paper_yaml_has_no_model_key(tmp_path, paper_scenario):
    sc = mm.load_scenario(car_config(2, robot={"links": [0.8, 0.8], "limits": {"omega_max": [1.0, 1.0]},
                                               "model": "car", "car": {"steer_rate": 3.0}}))  # fmt: skip
    assert sc.car.steer_rate == 3.0 and sc.initial_state.shape == (2 * 2 + 6,)
    mm.save_scenario(sc, tmp_path / "car.yaml")
    assert mm.load_scenario(tmp_path / "car.yaml") == sc
    assert "model" not in mm.scenario.scenario_to_dict(paper_scenario)["robot"]
    names = ("x", "y", "theta0", "theta1", "theta2", "v0", "omega1", "omega2", "phi", "gear")
    assert CAR.state_names(2) == names
    np.testing.assert_array_equal(CAR.paper_view(sc, sc.initial_state)[0, [0, 1, 2, 5, 7]],
                                  sc.initial_state[[0, 1, 2, 5, 6]])  # fmt: skip


@pytest.mark.parametrize(
    ("change", "fragment"),
    [
        ({"robot": {"model": "truck"}}, "robot.model"),
        ({"robot": {"car": {"steer_limit": 1.0}}}, "robot.car.steer_limit"),
        ({"robot": {"car": {"gear_gain": 0.8}}}, "robot.car.gear_gain"),
        ({"robot": {"car": {"steer_tau": -1}}}, "robot.car.steer_tau"),
        ({"robot": {"car": {"eps": "x"}}}, "robot.car.eps"),
        ({"initial": {"omega": [0.05] * 4}}, "initial.omega"),
        ({"initial": {"gear": 2.0}}, "initial.gear"),
    ],
)
def test_bad_car_settings_name_the_field(change, fragment):
    raw = car_config(3)
    for key, value in change.items():
        raw[key] = {**raw.get(key, {}), **value}
    with pytest.raises(ConfigError, match=fragment.replace(".", r"\.")) as info:
        mm.load_scenario(raw)
    assert "\n" not in str(info.value)


def test_unknown_car_key_and_car_only_keys_on_the_paper_model():
    with pytest.raises(UnknownKeyError, match=r"robot\.car\.steer_rat"):
        mm.load_scenario(car_config(1, robot={"links": [0.8], "car": {"steer_rat": 1.0}}))
    with pytest.raises(ConfigError, match=r"initial\.phi"):
        mm.load_scenario(chain_config(1) | {"initial": {"phi": 0.1}})


def test_initial_steering_beyond_the_lock_is_outside_the_domain():
    raw = car_config(1)
    raw["initial"]["phi"] = 1.3
    with pytest.raises(DomainError, match="steering lock"):
        mm.load_scenario(raw)
    sc = mm.load_scenario(car_config(1))
    x = sc.initial_state.copy()
    x[-2] = -sc.phi_max
    assert any("steering lock" in r for r in domain_violations(sc, x))

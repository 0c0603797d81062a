"""The MJCF generator: compiles and steps for every n, geometry matches the scenario, models/ fresh."""

import math
import re
from pathlib import Path

import mujoco
import numpy as np
import pytest
from helpers import chain_config

import mm_mujoco as mm
from mm_mujoco.errors import ConfigError
from mm_mujoco.sim import mjcf, vehicle

MODELS = Path(__file__).resolve().parents[2] / "models"


def chain_scenario(n: int, obstacles: int):
    """n links at Table II defaults with obstacles/2 random ellipses and obstacles/2 rods."""
    half = obstacles // 2
    return mm.load_scenario(
        chain_config(n, obstacles={"random": {"seed": 3, "ellipses": half, "rods": half}})
    )


def compiled(scenario, platform="wheeled", discs=False):
    model = mjcf.compile_model(scenario, platform, discs)
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("initial").id)
    mujoco.mj_forward(model, data)
    return model, data


def warning_names(data) -> list[str]:
    names = list(mujoco.mjtWarning.__members__)
    return [f"{names[i]} ×{c}" for i, c in enumerate(data.warning.number) if c]


@pytest.mark.parametrize("platform", mjcf.PLATFORMS)
@pytest.mark.parametrize("obstacles", [0, 40])
@pytest.mark.parametrize("n", range(1, 7))
def test_model_compiles_and_steps_one_second_without_warnings(n, obstacles, platform):
    sc = chain_scenario(n, obstacles)
    model, data = compiled(sc, platform)
    for _ in range(round(1.0 / model.opt.timestep)):  # the keyframe's controls, held
        mujoco.mj_step(model, data)
    assert warning_names(data) == []
    assert np.all(np.isfinite(data.qpos))
    free_dofs = 6 if platform == "wheeled" else 3
    wheel_dofs = 6 if platform == "wheeled" else 0  # 4 spins + 2 steering
    assert model.nv == free_dofs + n + wheel_dofs
    assert model.nu == n + (4 if platform == "wheeled" else 3)
    obstacle_geoms = [model.geom(i).name for i in range(model.ngeom)]
    assert sum(g.startswith(("ellipse", "rod")) for g in obstacle_geoms) == obstacles


@pytest.mark.parametrize("platform", mjcf.PLATFORMS)
def test_names_other_modules_rely_on_exist(paper_scenario, platform):
    model, _ = compiled(paper_scenario, platform)
    for camera in ("overview", "track", "chase"):
        model.camera(camera)
    model.body("chassis")
    model.site("ee")
    for k in range(1, paper_scenario.n + 1):
        model.body(f"link{k}")
    assert model.cam_mode[model.camera("overview").id] == mujoco.mjtCamLight.mjCAMLIGHT_FIXED
    assert model.cam_mode[model.camera("track").id] == mujoco.mjtCamLight.mjCAMLIGHT_TRACK


def test_end_effector_site_sits_at_the_tip_of_link_n(paper_scenario):
    model, data = compiled(paper_scenario, "ideal")
    n = paper_scenario.n
    tip = (
        data.xpos[model.body(f"link{n}").id]
        + paper_scenario.links[-1] * data.xmat[model.body(f"link{n}").id].reshape(3, 3)[:, 0]
    )
    np.testing.assert_allclose(data.site("ee").xpos, tip, atol=1e-12)


def test_ellipse_prisms_lie_within_one_percent_inside_their_ellipses(paper_scenario):
    model, data = compiled(paper_scenario)
    sc = paper_scenario
    for i, (centre, (a, b), psi) in enumerate(
        zip(sc.ellipse_center, sc.ellipse_axes, sc.ellipse_angle, strict=True)
    ):
        geom = model.geom(f"ellipse{i}")
        mesh = model.mesh(f"ellipse{i}")
        local = model.mesh_vert[mesh.vertadr[0] : mesh.vertadr[0] + mesh.vertnum[0]]
        world = data.geom_xpos[geom.id] + local @ data.geom_xmat[geom.id].reshape(3, 3).T
        d = world[:, :2] - centre
        u = (d[:, 0] * math.cos(psi) + d[:, 1] * math.sin(psi)) / a
        v = (-d[:, 0] * math.sin(psi) + d[:, 1] * math.cos(psi)) / b
        assert np.all(np.hypot(u, v) <= 1 + 1e-6)  # on the ellipse (float32 vertices): inscribed
        # the cross-section's edges, where it lies farthest inside: within 1 % radially
        ring = np.unique(np.round(np.c_[u, v], 12), axis=0)
        ring = ring[np.argsort(np.arctan2(ring[:, 1], ring[:, 0]))]
        mid = 0.5 * (ring + np.roll(ring, -1, axis=0))
        assert np.all(np.hypot(mid[:, 0], mid[:, 1]) >= 0.99)
        assert world[:, 2].min() <= 1e-6 and world[:, 2].max() >= sc.mujoco.height + 0.2


def _robot_collision_geoms(model):
    env = model.body("environment").id
    return [g for g in range(model.ngeom) if model.geom_conaffinity[g] & 2 and model.geom_bodyid[g] != env]


@pytest.mark.parametrize("platform", mjcf.PLATFORMS)
def test_robot_collision_geoms_stay_inside_their_protective_discs(paper_scenario, platform):
    """Each geom's horizontal extent plus the rod radius fits in its body's disc r_m (at p_m)."""
    sc = paper_scenario
    model, data = compiled(sc, platform)
    margin = sc.mujoco.rod_radius
    for g in _robot_collision_geoms(model):
        name = model.geom(g).name
        m = 0 if name == "chassis_box" else int(name.removeprefix("link"))
        body = model.body("chassis" if m == 0 else f"link{m}").id
        rot = data.xmat[body].reshape(3, 3)
        centre = data.xpos[body] + (0 if m == 0 else sc.links[m - 1] / 2) * rot[:, 0]
        gpos, grot, size = data.geom_xpos[g], data.geom_xmat[g].reshape(3, 3), model.geom_size[g]
        if model.geom_type[g] == mujoco.mjtGeom.mjGEOM_BOX:
            corners = [gpos + grot @ (size * [sx, sy, 0]) for sx in (-1, 1) for sy in (-1, 1)]
            reach = max(np.linalg.norm((c - centre)[:2]) for c in corners)
        else:  # capsule along its local z
            ends = [gpos + s * size[1] * grot[:, 2] for s in (-1, 1)]
            reach = max(np.linalg.norm((e - centre)[:2]) for e in ends) + size[0]
        assert reach + margin <= sc.radii[m] + 1e-12, name


def test_collisions_are_only_wheel_ground_and_robot_environment(paper_scenario):
    model, _ = compiled(paper_scenario)
    env, world = model.body("environment").id, 0
    kinds = {}
    for g in range(model.ngeom):
        name = model.geom(g).name
        if model.geom_bodyid[g] == env:
            kinds[g] = "environment"
        elif name == "ground":
            kinds[g] = "ground"
        elif name.startswith("wheel_"):
            kinds[g] = "wheel"
        elif model.geom_bodyid[g] != world:
            kinds[g] = "robot"
        else:
            kinds[g] = "other"
    pairs = set()
    for a in range(model.ngeom):
        for b in range(a + 1, model.ngeom):
            if (model.geom_contype[a] & model.geom_conaffinity[b]) or (
                model.geom_contype[b] & model.geom_conaffinity[a]
            ):
                pairs.add(tuple(sorted((kinds[a], kinds[b]))))
    assert pairs == {("ground", "wheel"), ("environment", "robot")}


def test_rods_reach_both_the_chassis_and_the_arm_heights(paper_scenario):
    model, data = compiled(paper_scenario)
    rod = model.geom("rod0")
    rod_z = data.geom_xpos[rod.id][2] + np.array([-1, 1]) * model.geom_size[rod.id][0]
    box = model.geom("chassis_box")
    box_z = data.geom_xpos[box.id][2] + np.array([-1, 1]) * model.geom_size[box.id][2]
    link = model.geom("link1")
    link_z = data.geom_xpos[link.id][2] + np.array([-1, 1]) * model.geom_size[link.id][0]
    assert rod_z[0] < box_z[1] and rod_z[1] > box_z[0]
    assert rod_z[0] < link_z[0] and rod_z[1] > link_z[1]
    assert link_z[0] > box_z[1]  # the arm clears the chassis top


@pytest.mark.parametrize("curvature", [0.7, -0.4, 1e-3])
def test_ackermann_wheels_share_the_turning_centre(curvature):
    wheelbase, track = 1.8, 0.8
    left, right = vehicle.ackermann(curvature, wheelbase, track)
    centre_y = 1 / curvature  # on the rear-axle line, rear-axle frame
    for angle, y in ((left, track / 2), (right, -track / 2)):
        # the wheel's axle line from (ℓ0, y) along (−sin φ, cos φ) meets x = 0 at the centre
        s = wheelbase / math.sin(angle)
        assert y + s * math.cos(angle) == pytest.approx(centre_y, rel=1e-9)


def test_steering_range_covers_the_inner_wheel_at_the_tightest_turn(paper_scenario):
    model, _ = compiled(paper_scenario)
    kappa = math.tan(paper_scenario.phi_max) / paper_scenario.platform_length
    inner = vehicle.ackermann(kappa, paper_scenario.platform_length, paper_scenario.platform_width)[0]
    assert inner > paper_scenario.phi_max
    assert model.jnt_range[model.joint("steer_left").id][1] == pytest.approx(inner)


@pytest.mark.parametrize("discs, group", [(False, mjcf.DISC_GROUP), (True, mjcf.VISIBLE_DISC_GROUP)])
def test_protective_discs_are_visual_and_hidden_unless_asked(paper_scenario, discs, group):
    model, _ = compiled(paper_scenario, discs=discs)
    for m in range(paper_scenario.n + 1):
        disc = model.geom(f"disc{m}")
        assert model.geom_group[disc.id] == group
        assert model.geom_size[disc.id][0] == pytest.approx(paper_scenario.radii[m])
        assert model.geom_contype[disc.id] == 0 and model.geom_conaffinity[disc.id] == 0
    hidden = mujoco.MjvOption().geomgroup  # MuJoCo's default visibility
    assert bool(hidden[group]) is discs


def test_unknown_platform_is_a_config_error(paper_scenario):
    with pytest.raises(ConfigError, match="mujoco.platform: 'tank'"):
        mjcf.build_model(paper_scenario, "tank")


def test_arm_plane_too_low_for_the_chassis_is_a_config_error():
    sc = mm.load_scenario(overrides=[("mujoco.height", 0.2)])
    with pytest.raises(ConfigError, match="mujoco.height"):
        mjcf.build_model(sc)


_NUMBER = re.compile(r"(-?\d+(?:\.\d*)?(?:[eE][-+]?\d+)?)")
# models/ is written with 17 significant digits, and the vertices and quaternions come from sin/cos,
# whose last bit depends on the CPU's SIMD path (numpy) and libm's variant: numbers match to this.
MODEL_RTOL = 1e-12


def _same_model_text(a: str, b: str) -> bool:
    """The same MJCF text up to the last bits of its numbers."""
    parts_a, parts_b = _NUMBER.split(a), _NUMBER.split(b)
    if len(parts_a) != len(parts_b) or parts_a[0::2] != parts_b[0::2]:
        return False
    return bool(np.allclose(np.array(parts_a[1::2], float), np.array(parts_b[1::2], float), rtol=MODEL_RTOL,
                            atol=1e-15))  # fmt: skip


def test_model_text_comparison_allows_rounding_and_nothing_more():
    text = '<geom pos="0.77831511428327782 0 2" name="link0"/>'
    assert _same_model_text(text, text.replace("27782", "27793"))  # ~1e-16: another CPU's rounding
    assert not _same_model_text(text, text.replace("0.778315", "0.778316"))  # a change
    assert not _same_model_text(text, text.replace("link0", "link1"))
    assert not _same_model_text(text, text.replace('name="link0"', 'name="link0" rgba="1 0 0 1"'))


def test_models_directory_is_up_to_date():
    """models/ must equal the generator's output (run models/regenerate.py after changes)."""
    expected = mjcf.bundled_model_files()
    present = {p.name for p in MODELS.glob("*.xml")}
    assert present == set(expected), "models/ is stale: run models/regenerate.py"
    for filename, (config, platform) in expected.items():
        scenario = mm.load_scenario(mm.config.bundled_config_path(config))
        assert _same_model_text((MODELS / filename).read_text(), mjcf.model_xml(scenario, platform)), (
            f"models/{filename} is stale: run models/regenerate.py"
        )

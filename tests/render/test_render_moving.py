"""Videos of moving obstacles: each frame poses the obstacles at its time (the run's schedule),
their tracks are drawn, and a fixed layout's frames carry nothing new.

The frames are drawn from samples of a standing robot at chosen times (no simulation needed):
what moves between them is the obstacles only. Frames are small (320x240).
"""

from __future__ import annotations

import numpy as np
import pytest
from test_render import project

import mm_mujoco as mm
from mm_mujoco.lbcs.motion import scenario_poses
from mm_mujoco.render import video as render
from mm_mujoco.render.moving import TRACK_RGBA, TrackOverlay, obstacle_placer
from mm_mujoco.render.overlays import Samples, end_effector_path, frame_spec, frame_specs
from mm_mujoco.report.moving import obstacle_tracks
from mm_mujoco.sim.moving import body_name

SIZE = (320, 240)
TIMES = (0.0, 10.0, 20.0)
ELLIPSE = {
    "center": [20.0, 30.0],
    "axes": [3.0, 2.0],
    "angle": 0.0,
    "motion": {"type": "linear", "velocity": [0.8, 0.3]},
}
ROD = {
    "start": [30.0, 12.0],
    "end": [36.0, 12.0],
    "motion": {"type": "circle", "center": [33.0, 18.0], "omega": 0.12},
}
FIXED = {"center": [40.0, 40.0], "axes": [2.0, 1.0], "angle": 0.5}


@pytest.fixture(scope="module")
def moving():
    """(scenario, model, samples) of a standing robot among one moving ellipse, one moving rod and
    one fixed ellipse, sampled at :data:`TIMES`."""
    from mm_mujoco.sim.mjcf import compile_model

    sc = mm.load_scenario({"obstacles": {"ellipses": [ELLIPSE, FIXED], "rods": [ROD]}})
    model = compile_model(sc)
    qpos = np.repeat(model.qpos0[None], len(TIMES), axis=0)
    samples = Samples(
        sc, np.array(TIMES), qpos, end_effector_path(model, qpos), None, {}, obstacle_placer(model, sc)
    )
    return sc, model, samples


def _reference_point(sc, kind, t):
    pose = scenario_poses(sc, t)
    if kind == "ellipse":
        return pose.ell_center[0]
    return 0.5 * (pose.rod_start[0] + pose.rod_end[0])


def test_the_placer_puts_each_mocap_body_where_the_schedule_has_it(moving):
    import mujoco

    sc, model, samples = moving
    data = mujoco.MjData(model)
    for index, t in enumerate(TIMES):
        data.mocap_pos[:], data.mocap_quat[:] = samples.mocap_at(index)
        mujoco.mj_kinematics(model, data)
        pose = scenario_poses(sc, t)
        ellipse = model.body(body_name("ellipse", 0)).id
        rod = model.body(body_name("rod", 0)).id
        np.testing.assert_allclose(data.xpos[ellipse][:2], pose.ell_center[0], atol=1e-12)
        np.testing.assert_allclose(data.xpos[rod][:2], _reference_point(sc, "rod", t), atol=1e-12)
    start, end = samples.mocap_at(0), samples.mocap_at(2)
    assert np.hypot(*(start[0][:, :2] - end[0][:, :2]).T).min() > 5.0  # both moved metres


@pytest.mark.render
@pytest.mark.parametrize("kind", ["ellipse", "rod"])
def test_frames_show_the_obstacle_where_the_camera_projects_its_schedule(moving, kind):
    """Per frame time, the moving geom's pixels (segmentation) are centred where the overview
    camera projects the obstacle's reference point then; they move between the frames."""
    sc, model, samples = moving
    geom = model.geom(f"{kind}0").id
    centres, projected = [], []
    with render.FrameRenderer(model, SIZE) as renderer:
        cam = renderer.camera_id("overview")
        for index, t in enumerate(TIMES):
            renderer.set_qpos(samples.qpos[index], samples.mocap_at(index))
            renderer.update_scene(cam)
            rows, cols = np.nonzero(renderer.segmentation() == geom)
            assert rows.size >= 4, f"{kind} at t = {t}: not in view"
            centres.append((cols.mean(), rows.mean()))
            point = [*_reference_point(sc, kind, t), renderer.data.geom_xpos[geom][2]]  # mid-height
            projected.append(project(renderer.model, renderer.data, cam, point, SIZE))
    centres, projected = np.array(centres), np.array(projected)
    print(f"{kind}: pixel centres {centres.round(1).tolist()}, projected {projected.round(1).tolist()}")
    assert np.abs(centres - projected).max() < 2.5
    assert np.hypot(*(centres[-1] - centres[0])) > 15.0  # it moved across the frame


@pytest.mark.render
def test_the_video_frames_move_the_obstacles_and_keep_the_fixed_ones(moving):
    """Frames drawn by the video pipeline (single overview layout): between t = 0 and t = 20 s the
    pixels change where the moving ellipse was and is now, and not over the fixed ellipse."""
    sc, model, samples = moving
    overlays = render.default_overlays(sc, model, trail=False)
    options = render.video_options(layout="single", camera="overview", size=SIZE)
    drawing = render.make_drawing(model, sc, options, overlays)
    schedule = [(0, 1), (2, 1)]
    with render.FrameRenderer(model, SIZE) as renderer:
        cam = renderer.camera_id("overview")
        renderer.update_scene(cam)
        spots = {
            name: np.round(project(renderer.model, renderer.data, cam, [*xy, 0.5], SIZE)).astype(int)
            for name, xy in (
                ("before", _reference_point(sc, "ellipse", TIMES[0])),
                ("after", _reference_point(sc, "ellipse", TIMES[2])),
                ("fixed", FIXED["center"]),
            )
        }
    with render.FrameSource(drawing) as source:
        first, last = (
            np.flipud(f[0]).astype(int) for f in source.frames(frame_specs(samples, schedule, overlays))
        )
    change = {name: np.abs(first[v, u] - last[v, u]).sum() for name, (u, v) in spots.items()}
    print(f"pixel change (sum of |Δrgb|) at the ellipse before, after, the fixed one: {change}")
    assert change["before"] > 60 and change["after"] > 60
    assert change["fixed"] == 0


def test_tracks_follow_the_schedule_over_the_whole_run(moving):
    sc, model, samples = moving
    overlay = TrackOverlay(sc, points=50)
    lines = overlay.frame(samples, 0).geoms
    assert len(lines) == 2 and overlay.max_geoms == 2 * 49
    assert overlay.frame(samples, 2).geoms == lines  # the whole run's track in every frame
    t = np.linspace(0.0, TIMES[-1], 50)
    for line, kind in zip(lines, ("ellipse", "rod"), strict=True):
        expected = np.array([_reference_point(sc, kind, s) for s in t])
        np.testing.assert_allclose(line.points[:, :2], expected, atol=1e-12)
    assert [track.shape for track in obstacle_tracks(sc, 5.0, 7)] == [(7, 2), (7, 2)]
    overlays = render.default_overlays(sc, model)
    assert any(isinstance(o, TrackOverlay) for o in overlays)
    drawn = [g for g in frame_spec(samples, 1, overlays).geoms if g.rgba == TRACK_RGBA]
    tracks = obstacle_tracks(sc, TIMES[-1])
    assert len(drawn) == len(tracks) == 2
    for line, track in zip(drawn, tracks, strict=True):
        np.testing.assert_array_equal(line.points[:, :2], track)


def test_a_fixed_layout_gets_no_mocap_poses_and_no_tracks():
    from mm_mujoco.sim.mjcf import compile_model

    sc = mm.load_scenario({"obstacles": {"ellipses": [FIXED]}})
    model = compile_model(sc)
    assert model.nmocap == 0 and obstacle_placer(model, sc) is None
    qpos = model.qpos0[None]
    samples = Samples(sc, np.zeros(1), qpos, end_effector_path(model, qpos), None)
    overlays = render.default_overlays(sc, model)
    assert not any(isinstance(o, TrackOverlay) for o in overlays)
    assert frame_spec(samples, 0, overlays).mocap is None


@pytest.mark.render
@pytest.mark.slow
def test_a_mujoco_run_video_moves_the_obstacles_on_the_runs_own_schedule(tmp_path):
    """``mm-mujoco run --video`` of a moving layout (the library call): the frames pose the
    obstacles from the run's scenario exactly where the run recorded its mocap bodies; the video's
    first and last frames differ where the moving ellipse was and is, not over the fixed one; and
    ``render RUN_DIR`` draws the same frames again."""
    from helpers import decode

    from mm_mujoco.runs.results import load_run, prepare_run_dir, write_run
    from mm_mujoco.sim.backend import write_model_xml
    from mm_mujoco.sim.mjcf import compile_model
    from mm_mujoco.sim.recording import MujocoRecording

    ellipse = {**ELLIPSE, "center": [12.0, 9.0], "motion": {"type": "linear", "velocity": [-3.0, 1.0]}}
    sc = mm.load_scenario({"sim": {"t_max": 2.0}, "obstacles": {"ellipses": [ellipse, FIXED], "rods": [ROD]}})
    out = prepare_run_dir(tmp_path / "run", sc)
    size = (320, 180)
    options = {"layout": "single", "camera": "overview", "size": size, "fps": 10, "speed": 1.0}
    run = render.simulate_with_video(sc, out, **options)
    write_model_xml(sc, out / "model.xml")
    write_run(run, out, figures=False)
    model = compile_model(sc)
    samples = render.run_samples(load_run(out, MujocoRecording.from_saved), model)
    recorded = run.arrays()["mocap_pos"]
    for index in (0, len(run.t) // 2, len(run.t) - 1):
        np.testing.assert_array_equal(samples.mocap_at(index)[0], recorded[index])
    with render.FrameRenderer(model, size) as renderer:
        cam = renderer.camera_id("overview")
        renderer.update_scene(cam)
        spots = {
            name: np.round(project(renderer.model, renderer.data, cam, [*xy, 0.5], size)).astype(int)
            for name, xy in (
                ("before", _reference_point(sc, "ellipse", 0.0)),
                ("after", _reference_point(sc, "ellipse", float(run.t[-1]))),
                ("fixed", FIXED["center"]),
            )
        }
    frames, _ = decode(out / "video-overview.mp4")
    first, last = frames[0].astype(int), frames[-1].astype(int)
    change = {name: np.abs(first[v, u] - last[v, u]).sum() for name, (u, v) in spots.items()}
    print(f"video: pixel change (sum of |Δrgb|) at the ellipse before, after, the fixed one: {change}")
    assert change["before"] > 60 and change["after"] > 60 and change["fixed"] < 20
    again = render.render_run_dir(out, out_dir=tmp_path / "again", **options)
    np.testing.assert_array_equal(decode(again[0])[0], frames)

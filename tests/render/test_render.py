"""Headless video: options, the frame schedule, the mp4 and its frames, render RUN_DIR.

Videos are tiny (160x120 / 320x240) and runs short (sim.t_max = 2 s) to keep the suite fast.
"""

from __future__ import annotations

import ctypes.util
import dataclasses
import math
import os
import re
import shutil
import subprocess
import sys

import imageio.v3 as iio
import numpy as np
import pytest
from helpers import decode

import mm_mujoco as mm
from mm_mujoco.errors import RenderError
from mm_mujoco.render import video as render

T_MAX = 2.0
SIZE = (320, 240)
FPS = 30
SPEED = 1.0  # 1 sim s per video s: 2 s of run → 61 frames


def copy_run(src, dst):
    """A copy of a run directory to change (the module's fixtures are shared)."""
    shutil.copytree(src, dst)
    return dst


@pytest.fixture(scope="module")
def short_scenario():
    return mm.load_scenario(overrides=[("sim.t_max", T_MAX)])


@pytest.fixture(scope="module")
def plain_run(short_scenario):
    from mm_mujoco.sim.backend import simulate

    return simulate(short_scenario)


@pytest.fixture(scope="module")
def video_run(short_scenario, tmp_path_factory):
    """(Run, run directory) of a short wheeled run rendered while simulating, written to disk."""
    from mm_mujoco.runs.results import prepare_run_dir, write_run
    from mm_mujoco.sim.backend import write_model_xml

    out = prepare_run_dir(tmp_path_factory.mktemp("video_run"), short_scenario)
    run = render.simulate_with_video(short_scenario, out, size=SIZE, fps=FPS, speed=SPEED)
    write_model_xml(short_scenario, out / "model.xml")
    write_run(run, out, figures=False)
    return run, out


# ---------------------------------------------------------------------------------------------
# options (no GL needed)
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "text, expected", [("1280x720", (1280, 720)), ("160X120", (160, 120)), ((64, 48), (64, 48))]
)
def test_parse_size_reads_width_by_height(text, expected):
    assert render.parse_size(text) == expected


@pytest.mark.parametrize("text", ["1280", "wide x tall", "1281x720", "1280x8", "9000x720", "0x0"])
def test_parse_size_rejects_bad_sizes_naming_the_option(text):
    with pytest.raises(RenderError, match="^size: "):
        render.parse_size(text)


def test_unknown_camera_lists_the_valid_names():
    with pytest.raises(RenderError, match="^camera: 'top' is not one of overview, track, chase"):
        render.check_cameras(["overview", "top"])


@pytest.mark.parametrize(
    "option, value",
    [
        ("fps", 0),
        ("fps", 2.5),
        ("speed", -1.0),
        ("speed", math.inf),
        ("gl", "glx"),
        ("layout", "grid"),
        ("workers", 0),
        ("workers", 1.5),
    ],
)
def test_bad_video_options_name_the_option(option, value):
    with pytest.raises(RenderError, match=f"^{option}: "):  # the library's name; the CLI maps it
        render.video_options(**{option: value})


def test_camera_alone_means_single_camera_videos_named_after_the_camera():
    options = render.video_options(camera=["chase", "track"])
    assert options.layout == "single"
    assert options.videos() == ["video-chase.mp4", "video-track.mp4"]
    assert options.posters() == ["poster-chase.png", "poster-track.png"]
    assert render.video_options().videos() == ["video.mp4"]
    with pytest.raises(RenderError, match="^camera: names single-camera videos; layout='split'"):
        render.video_options(layout="split", camera="chase")


def test_video_options_live_in_their_module_and_render_re_exports_them():
    from mm_mujoco.render import options as video_options

    assert render.VideoOptions is video_options.VideoOptions
    assert render.video_options is video_options.video_options and render.parse_size is video_options.parse_size


def test_options_come_from_one_source():
    options = render.video_options(size=(64, 48))
    assert render.resolve_options(options) is options  # passed down as built, not checked again
    assert render.resolve_options({"size": "64x48"}) == options == render.resolve_options(None, size="64x48")
    with pytest.raises(RenderError, match="^options: give VideoOptions or keywords \\(fps\\), not both"):
        render.resolve_options(options, fps=10)


def test_bad_options_fail_before_simulating(short_scenario, tmp_path):
    with pytest.raises(RenderError, match="^size: "):
        render.simulate_with_video(short_scenario, tmp_path, size="1280x")
    assert not any(tmp_path.iterdir())


@pytest.mark.parametrize("duration", [31.0, 95.36, 130.0, 406.0, 599.9, 1500.0, 3600.0, 1e5])
def test_default_speed_makes_a_22_to_30_s_video_of_any_long_run(duration):
    # 95.36 s: the bundled paper run; 406 s: the car run that made a 101.5 s video at speed 4
    from mm_mujoco.render.options import VIDEO_MIN_S, VIDEO_SECONDS, default_speed

    speed = default_speed(duration)
    assert VIDEO_MIN_S <= duration / speed <= VIDEO_SECONDS
    options = render.video_options()  # no speed given: chosen per run
    assert options.speed is None and options.for_duration(duration).speed == speed
    assert render.video_options(speed=4.0).for_duration(duration).speed == 4.0  # a given one stays


@pytest.mark.parametrize(
    "duration, speed", [(0.0, 1.0), (2.0, 1.0), (30.0, 1.0), (95.36, 4.0), (406.0, 15.0)]
)
def test_default_speed_is_a_round_number_and_real_time_for_a_short_run(duration, speed):
    from mm_mujoco.render.options import default_speed

    assert default_speed(duration) == speed


@pytest.mark.render
@pytest.mark.slow
def test_a_default_video_says_its_frames_and_expected_time_first(video_run, tmp_path):
    import io
    import json

    from mm_mujoco.runs.progress import Progress

    _, out = video_run
    lines = io.StringIO()
    progress = Progress("render", 0, "frames", stream=lines, bar=False, every_s=1e9)
    render.render_run_dir(out, size=(160, 120), out_dir=tmp_path / "video", progress=progress)
    text = lines.getvalue().splitlines()
    assert text[0] == f"render: 61 frames, a 2.0 s video of {T_MAX:.1f} s simulated (1x, 30 fps)"
    estimate = r"render: \d+\.\d\d s per frame \(frames 10-20\): about \d+ s for the other 41"
    assert re.fullmatch(estimate, text[1]), text[1]
    frames, _ = decode(tmp_path / "video" / "video.mp4")
    assert len(frames) == 61  # real time: a 2 s run makes a 2 s video
    copy = copy_run(out, tmp_path / "run")
    render.render_run_dir(copy, size=(160, 120), force=True)
    info = json.loads((copy / "summary.json").read_text())["videos"]["video.mp4"]
    assert info["speed"] == 1.0 and info["frames"] == 61  # the speed chosen is recorded


def test_frame_k_shows_the_first_sample_at_or_after_its_time():
    dt, frame_dt = 0.02, 4.0 / 30  # default speed and fps: frames every 6.67 samples
    times = np.arange(500) * dt
    shown = []
    frames = 0
    for i, t in enumerate(times):
        due = render.frames_due(t, frames, frame_dt)
        shown += [i] * due
        frames += due
    expected = [math.ceil(k * frame_dt / dt - 1e-9) for k in range(len(shown))]
    assert shown == expected
    assert len(shown) == math.floor(times[-1] / frame_dt) + 1


def test_sparse_samples_repeat_frames():
    # 0.1 s between samples, 30 frames per sim second: each later sample stands for 3 frames
    counts, frames = [], 0
    for i in range(4):
        counts.append(render.frames_due(0.1 * i, frames, 1 / 30))
        frames += counts[-1]
    assert counts == [1, 3, 3, 3]


# ---------------------------------------------------------------------------------------------
# the in-run video
# ---------------------------------------------------------------------------------------------


@pytest.mark.render
@pytest.mark.slow
def test_video_does_not_change_the_trajectory(plain_run, video_run):
    run, _ = video_run
    plain = plain_run.arrays()
    rendered = run.arrays()
    assert plain.keys() == rendered.keys()
    for key in plain:
        np.testing.assert_array_equal(rendered[key], plain[key], err_msg=key)
    assert run.outcome == plain_run.outcome


@pytest.mark.render
@pytest.mark.slow
def test_video_decodes_with_the_expected_frames_size_and_fps(video_run):
    run, out = video_run
    frames, meta = decode(out / "video.mp4")
    assert run.t[-1] == pytest.approx(T_MAX)
    expected = math.floor(T_MAX * FPS / SPEED + 1e-9) + 1  # frame k at k/30 s, the last at 2 s
    assert frames.shape == (expected, SIZE[1], SIZE[0], 3)
    assert meta["fps"] == FPS
    assert meta["codec"] == "h264"
    assert meta["pix_fmt"].startswith("yuv420p")
    assert run.extra_summary["videos"]["video.mp4"]["frames"] == expected


@pytest.mark.render
@pytest.mark.slow
def test_frames_are_not_blank_and_the_robot_moves(video_run):
    _, out = video_run
    frames, _ = decode(out / "video.mp4")
    assert frames.reshape(len(frames), -1).std(axis=1).min() > 10.0
    moved = np.abs(frames[-1].astype(int) - frames[0].astype(int)).max(axis=2)
    assert (moved > 40).sum() > 20  # the robot (and the text) changed between first and last


@pytest.mark.render
@pytest.mark.slow
def test_poster_is_the_last_frame_and_keyframes_exist(video_run):
    _, out = video_run
    frames, _ = decode(out / "video.mp4")
    poster = iio.imread(out / "poster.png")
    assert poster.shape == frames[-1].shape
    assert np.abs(poster.astype(int) - frames[-1].astype(int)).mean() < 4.0  # H.264 loss only
    assert np.abs(poster.astype(int) - frames[0].astype(int)).mean() > 1.0
    assert iio.imread(out / "keyframes.png").shape == (SIZE[1], SIZE[0], 3)


def project(model, data, camera: int, point, size):
    """Pixel (column, row from the top) of a world point in a fixed camera (pinhole, fovy)."""
    w, h = size
    rotation = data.cam_xmat[camera].reshape(3, 3)  # columns: right, up, backwards
    local = rotation.T @ (np.asarray(point) - data.cam_xpos[camera])
    focal = 0.5 * h / math.tan(math.radians(model.cam_fovy[camera]) / 2)
    return w / 2 + focal * local[0] / -local[2], h / 2 - focal * local[1] / -local[2]


@pytest.mark.render
@pytest.mark.slow
def test_robot_pixels_sit_where_the_overview_camera_projects_the_platform(video_run, tmp_path):
    run, out = video_run
    from mm_mujoco.sim.mjcf import compile_model

    model = compile_model(run.scenario)
    with render.FrameRenderer(model, SIZE) as renderer:
        renderer.set_qpos(run.recording.qpos[0])
        cam = renderer.camera_id("overview")
        renderer.update_scene(cam)
        ids = renderer.segmentation()
        box = model.geom("chassis_box").id
        u, v = project(renderer.model, renderer.data, cam, renderer.data.geom_xpos[box], SIZE)
    rows, cols = np.nonzero(ids == box)
    assert rows.size >= 4
    assert abs(cols.mean() - u) < 1.5 and abs(rows.mean() - v) < 1.5
    # the overview video shows the chassis colour (blue) there
    overview = render.render_run_dir(
        out, camera="overview", size=SIZE, fps=FPS, speed=SPEED, out_dir=tmp_path
    )[0]
    assert overview.name == "video-overview.mp4"
    first = decode(overview)[0][0].astype(int)
    chassis = first[rows, cols].mean(axis=0)
    assert chassis[2] > chassis[0] + 40


@pytest.mark.render
@pytest.mark.slow
def test_render_run_dir_reproduces_the_in_run_frames(video_run, tmp_path):
    _, out = video_run
    paths = render.render_run_dir(out, size=SIZE, fps=FPS, speed=SPEED, out_dir=tmp_path)
    assert [p.name for p in paths] == ["video.mp4", "poster.png", "keyframes.png"]
    np.testing.assert_array_equal(decode(tmp_path / "video.mp4")[0], decode(out / "video.mp4")[0])
    for name in ("poster.png", "keyframes.png"):
        np.testing.assert_array_equal(iio.imread(tmp_path / name), iio.imread(out / name))


@pytest.mark.render
@pytest.mark.slow
def test_several_cameras_give_one_video_each(video_run, tmp_path):
    _, out = video_run
    paths = render.render_run_dir(
        out, camera=("track", "chase"), size=(160, 120), speed=7.0, out_dir=tmp_path
    )
    assert [p.name for p in paths] == [
        "video-track.mp4",
        "video-chase.mp4",
        "poster-track.png",
        "poster-chase.png",
    ]
    track, chase = (decode(p)[0] for p in paths[:2])
    expected = math.floor(T_MAX * FPS / 7.0) + 2  # + the last sample, between frames
    assert track.shape == chase.shape == (expected, 120, 160, 3)
    assert np.abs(track[0].astype(int) - chase[0].astype(int)).mean() > 5.0


@pytest.mark.render
@pytest.mark.slow
def test_protective_discs_add_pixels_when_asked(video_run, tmp_path):
    _, out = video_run
    posters = []
    for discs in (False, True):
        paths = render.render_run_dir(
            out, camera="track", size=SIZE, speed=8.0, discs=discs, out_dir=tmp_path / str(discs)
        )
        posters.append(iio.imread(paths[1]).astype(int))
    changed = np.abs(posters[1] - posters[0]).max(axis=2) > 10
    assert changed.sum() > 500  # translucent discs r0..rn of a few metres around the robot


@pytest.mark.render
@pytest.mark.slow
def test_trail_is_drawn_in_its_colour_when_asked(video_run, tmp_path):
    _, out = video_run
    posters = []
    for trail in (False, True):
        paths = render.render_run_dir(
            out, camera="track", size=SIZE, speed=8.0, trail=trail, out_dir=tmp_path / str(trail)
        )
        posters.append(iio.imread(paths[1]).astype(int))
    changed = np.abs(posters[1] - posters[0]).max(axis=2) > 40
    assert changed.sum() > 50
    r, g, b = posters[1][changed].mean(axis=0)  # magenta: red and blue over green
    assert min(r, b) > g + 60


@pytest.mark.render
def test_text_overlay_is_drawn_top_left():
    import mujoco

    model = mujoco.MjModel.from_xml_string(
        '<mujoco><worldbody><light pos="0 0 3"/><geom type="plane" size="3 3 .1"/>'
        '<camera name="overview" pos="0 0 4"/></worldbody></mujoco>'
    )
    with render.FrameRenderer(model, SIZE) as renderer:
        renderer.update_scene(renderer.camera_id("overview"))
        plain = renderer.draw().astype(int)
        text = renderer.draw(("t", "12.34 s")).astype(int)
    rows, cols = np.nonzero(np.abs(text - plain).max(axis=2) > 30)
    assert rows.size > 50
    h, w = SIZE[1], SIZE[0]
    assert cols.max() < w / 2 and rows.min() > h / 2  # pixels come bottom row first


@pytest.mark.render
@pytest.mark.slow
def test_render_refuses_a_run_without_qpos(video_run, tmp_path):
    run, out = video_run
    from mm_mujoco.runs.results import write_run

    run_dir = copy_run(out, tmp_path / "no_qpos")
    stripped = dataclasses.replace(run, recording=None)
    write_run(stripped, run_dir, figures=False)
    with pytest.raises(RenderError, match="no recorded qpos"):
        render.render_run_dir(run_dir)


def test_render_refuses_a_directory_that_is_not_a_run(tmp_path):
    with pytest.raises(RenderError, match="run_dir: .* is not a run directory"):
        render.render_run_dir(tmp_path)


# ---------------------------------------------------------------------------------------------
# GL backends (fresh processes: MUJOCO_GL is read at mujoco's first import)
# ---------------------------------------------------------------------------------------------

_FRAME_SCRIPT = """
import mm_mujoco, mujoco, numpy as np
from mm_mujoco.render.video import FrameRenderer, RenderError
model = mujoco.MjModel.from_xml_string(
    '<mujoco><worldbody><light pos="0 0 3"/><geom type="plane" size="2 2 .1"/>'
    '<camera name="overview" pos="0 0 4"/><geom type="box" size=".5 .5 .5" rgba="1 0 0 1"/>'
    '</worldbody></mujoco>')
try:
    with FrameRenderer(model, (64, 48)) as r:
        r.update_scene(r.camera_id("overview"))
        print(r.gl_backend, float(r.draw().std()))
except RenderError as exc:
    print("RenderError:", exc)
"""


def run_frame_script(**env):
    """The script's last line in a fresh interpreter (this one's PyOpenGL platform not inherited)."""
    base = {k: v for k, v in os.environ.items() if k not in ("PYOPENGL_PLATFORM", "MUJOCO_GL")}
    result = subprocess.run(
        [sys.executable, "-c", _FRAME_SCRIPT],
        capture_output=True,
        text=True,
        env={**base, **env},
        timeout=120,
        check=True,
    )
    return result.stdout.strip().splitlines()[-1]


@pytest.mark.render
@pytest.mark.skipif(ctypes.util.find_library("OSMesa") is None, reason="libosmesa6 not installed")
def test_osmesa_renders_when_asked():
    backend, std = run_frame_script(MUJOCO_GL="osmesa").split()
    assert backend == "osmesa" and float(std) > 10


@pytest.mark.render
def test_no_gl_context_gives_one_line_naming_the_backends_tried():
    line = run_frame_script(MUJOCO_GL="egl", MUJOCO_EGL_DEVICE_ID="99")
    assert line.startswith("RenderError: no OpenGL context: tried egl (")
    assert "; osmesa (" in line and "MUJOCO_GL=egl|osmesa" in line


# ---------------------------------------------------------------------------------------------
# layouts, legend, target beacon
# ---------------------------------------------------------------------------------------------


@pytest.mark.render
def test_split_overview_shows_the_whole_workspace_inside_its_panel(short_scenario):
    from mm_mujoco.render.scene import workspace_view
    from mm_mujoco.sim.mjcf import compile_model

    model = compile_model(short_scenario)
    size = (360, 360)  # the split layout's left panel at 640x360
    with render.FrameRenderer(model, size) as renderer:
        renderer.update_scene(workspace_view(short_scenario.workspace, 1.0, model.vis.global_.fovy))
        ids = renderer.segmentation()
    walls = [model.geom(f"wall_{side}").id for side in ("left", "lower", "right", "upper")]
    for wall in walls:
        assert (ids == wall).sum() > 20, model.geom(wall).name
    border = np.concatenate([ids[0], ids[-1], ids[:, 0], ids[:, -1]])
    assert not np.isin(border, walls).any()  # every wall lies inside the panel, none cut


def _colour_pixels(image, rgb, tol=40):
    return (np.abs(image.astype(int) - np.array(rgb)).max(axis=2) <= tol).sum()


@pytest.mark.render
@pytest.mark.slow
def test_split_frame_shows_the_robot_close_up_beside_the_workspace_and_a_legend(video_run, tmp_path):
    _, out = video_run
    render.render_run_dir(out, size=(1280, 720), speed=8.0, out_dir=tmp_path)
    poster = iio.imread(tmp_path / "poster.png")  # the last frame of video.mp4, split layout
    h, w = poster.shape[:2]
    left = int(w * 0.5625)
    close = poster[: int(h * 0.58), left:]
    overview = poster[:, :left]
    chassis = (51, 102, 204)  # material "chassis" (0.2, 0.4, 0.8), lit
    # the robot is a few pixels in the overview and a large patch in the close-up
    assert _colour_pixels(close, chassis, 60) > 20 * max(_colour_pixels(overview, chassis, 60), 1)
    assert _colour_pixels(close, chassis, 60) > 0.01 * close.shape[0] * close.shape[1]
    # the legend's swatches (opaque colours) sit in the lower right
    info = poster[int(h * 0.58) :, left:]
    for rgb in ((26, 230, 51), (217, 26, 191), (26, 26, 31)):  # target, path, rod swatches
        assert _colour_pixels(info, rgb, 12) >= 9, rgb


@pytest.mark.render
def test_target_beacon_stands_out_above_the_disc(short_scenario):
    from mm_mujoco.render.overlays import BEACON_RGBA, TargetOverlay
    from mm_mujoco.sim.mjcf import compile_model

    model = compile_model(short_scenario)
    beacon = TargetOverlay(short_scenario, model_has_disc=True).frame(None, 0).geoms[0]
    assert beacon.rgba == BEACON_RGBA and beacon.pos[2] > 0.5  # a column standing over the disc
    with render.FrameRenderer(model, SIZE) as renderer:
        renderer.update_scene(renderer.camera_id("overview"))
        plain = renderer.draw().astype(int)
        renderer.add(beacon)
        shown = renderer.draw().astype(int)
    changed = np.abs(shown - plain).max(axis=2) > 20
    assert changed.sum() > 30
    r, g, b = shown[changed].mean(axis=0)
    assert g > r + 40 and g > b + 40  # green


# ---------------------------------------------------------------------------------------------
# parallel rendering, file names, refusals, the list of videos
# ---------------------------------------------------------------------------------------------


@pytest.mark.render
@pytest.mark.slow
def test_frames_from_two_workers_are_bit_identical_to_one_process(video_run):
    from mm_mujoco.render.frames import FrameSource
    from mm_mujoco.sim.mjcf import compile_model

    run, _ = video_run
    model = compile_model(run.scenario)
    options = render.video_options(size=SIZE, fps=FPS, speed=SPEED)
    samples = render.run_samples(run, model)
    schedule = render.frame_schedule(samples.t, options.frame_dt)[:14]  # 4 chunks, uneven last
    frames = {}
    for workers in (1, 2):
        overlays = render.default_overlays(run.scenario, model)
        with FrameSource(render.make_drawing(model, run.scenario, options, overlays), workers) as source:
            frames[workers] = [f[0] for f in source.frames(render.frame_specs(samples, schedule, overlays))]
    assert len(frames[2]) == len(frames[1]) == 14
    for a, b in zip(frames[1], frames[2], strict=True):
        np.testing.assert_array_equal(a, b)
    assert not np.array_equal(frames[1][0], frames[1][-1])  # the frames differ: order is tested


@pytest.mark.render
@pytest.mark.slow
def test_render_with_workers_writes_the_same_video_as_one_process(video_run, tmp_path):
    _, out = video_run
    for workers in (1, 2):
        render.render_run_dir(
            out, size=(160, 120), speed=4.0, workers=workers, out_dir=tmp_path / str(workers)
        )
    np.testing.assert_array_equal(
        decode(tmp_path / "1" / "video.mp4")[0], decode(tmp_path / "2" / "video.mp4")[0]
    )
    for name in ("poster.png", "keyframes.png"):
        np.testing.assert_array_equal(iio.imread(tmp_path / "1" / name), iio.imread(tmp_path / "2" / name))


@pytest.mark.render
@pytest.mark.slow
def test_render_camera_writes_its_own_file_refuses_to_replace_and_keeps_the_list_true(video_run, tmp_path):
    import json

    run_dir = copy_run(video_run[1], tmp_path / "run")
    before = {p.name: p.read_bytes() for p in run_dir.glob("*.mp4")} | {
        "poster.png": (run_dir / "poster.png").read_bytes()
    }
    paths = render.render_run_dir(run_dir, camera="chase", size=(160, 120), speed=8.0)
    assert [p.name for p in paths] == ["video-chase.mp4", "poster-chase.png"]
    for name, data in before.items():  # video.mp4 and poster.png untouched
        assert (run_dir / name).read_bytes() == data
    videos = json.loads((run_dir / "summary.json").read_text())["videos"]
    assert sorted(videos) == ["video-chase.mp4", "video.mp4"]
    assert videos["video-chase.mp4"]["cameras"] == ["chase"] and videos["video-chase.mp4"]["size"] == [
        160,
        120,
    ]
    assert videos["video.mp4"]["layout"] == "split" and videos["video.mp4"]["size"] == list(SIZE)
    # a second render of the same camera is refused, nothing written; --force replaces it
    stamp = (run_dir / "video-chase.mp4").stat().st_mtime_ns
    with pytest.raises(RenderError, match="video-chase.mp4: exists; force=True replaces it"):
        render.render_run_dir(run_dir, camera="chase", size=(320, 240))
    assert (run_dir / "video-chase.mp4").stat().st_mtime_ns == stamp
    render.render_run_dir(run_dir, camera="chase", size=(320, 240), speed=8.0, force=True)
    videos = json.loads((run_dir / "summary.json").read_text())["videos"]
    assert videos["video-chase.mp4"]["size"] == [320, 240]
    assert decode(run_dir / "video-chase.mp4")[0].shape[1:3] == (240, 320)
    # a video removed by hand leaves the list at the next render
    (run_dir / "video.mp4").unlink()
    render.render_run_dir(run_dir, camera="track", size=(160, 120), speed=8.0)
    videos = json.loads((run_dir / "summary.json").read_text())["videos"]
    assert sorted(videos) == ["video-chase.mp4", "video-track.mp4"]
    assert not [p.name for p in run_dir.iterdir() if p.name.startswith(".")]  # no temporaries


class _FailingOverlay:
    """Raises at its third frame: a render that stops half-way."""

    max_geoms = 0

    def legend(self):
        return []

    def frame(self, samples, index):
        if index > 10:
            raise RuntimeError("overlay failed")
        return render.OverlayItems()


@pytest.mark.render
@pytest.mark.slow
def test_a_render_failing_half_way_leaves_no_partial_video(video_run, tmp_path):
    _, out = video_run
    with pytest.raises(RuntimeError, match="overlay failed"):
        render.render_run_dir(out, size=(160, 120), out_dir=tmp_path, overlays=[_FailingOverlay()])
    assert list(tmp_path.iterdir()) == []


class _MarkerOverlay:
    """An overlay as other developers will add one: a red sphere at the target, a text row."""

    max_geoms = 1

    def __init__(self, scenario):
        self.centre = (*map(float, scenario.target_center), 1.0)

    def legend(self):
        return [render.LegendEntry("marker", (1.0, 0.0, 0.0, 1.0))]

    def frame(self, samples, index):
        sphere = render.Geom("sphere", (1.5, 1.5, 1.5), self.centre, (1.0, 0.0, 0.0, 1.0))
        return render.OverlayItems((sphere,), (("gear", f"{index % 3}"),))


@pytest.mark.render
@pytest.mark.slow
def test_an_overlay_hook_adds_geoms_text_and_a_legend_entry(video_run, tmp_path):
    run, out = video_run
    from mm_mujoco.sim.mjcf import compile_model

    overlays = [
        *render.default_overlays(run.scenario, compile_model(run.scenario)),
        _MarkerOverlay(run.scenario),
    ]
    options = dict(size=SIZE, speed=8.0)
    render.render_run_dir(out, out_dir=tmp_path / "plain", **options)
    render.render_run_dir(out, out_dir=tmp_path / "marked", overlays=overlays, **options)
    plain, marked = (iio.imread(tmp_path / d / "poster.png").astype(int) for d in ("plain", "marked"))
    changed = np.abs(marked - plain).max(axis=2) > 60
    assert _colour_pixels(marked[changed].reshape(-1, 1, 3), (230, 20, 20), 70) > 30  # sphere + swatch


@pytest.mark.render
@pytest.mark.slow
def test_a_tiny_speed_is_refused_before_rendering(video_run, tmp_path):
    _, out = video_run
    with pytest.raises(RenderError, match="^speed: 1e-300 sim s per video s"):
        render.render_run_dir(out, speed=1e-300, out_dir=tmp_path)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.render
@pytest.mark.slow
def test_cli_render_camera_exits_2_on_an_existing_video_and_force_replaces_it(video_run, tmp_path, capsys):
    from mm_mujoco.cli import main

    run_dir = copy_run(video_run[1], tmp_path / "run")
    args = [
        "render",
        str(run_dir),
        "--camera",
        "track",
        "--size",
        "160x120",
        "--speed",
        "8",
        "--render-workers",
        "1",
    ]
    assert main(args) == 0
    assert (run_dir / "video-track.mp4").is_file()
    assert main(args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[0] == "render: 9 frames, a 0.3 s video of 2.0 s simulated (8x, 30 fps)"  # the first run's
    assert err[1:] == [
        f"mm-mujoco render: error: {run_dir / 'video-track.mp4'}: exists; --force replaces it "
        "(or --camera NAME writes video-NAME.mp4 beside it)"
    ]
    assert main([*args, "--force"]) == 0
    assert main(["render", str(run_dir), "--layout", "split", "--camera", "chase"]) == 2
    assert "--camera: names single-camera videos" in capsys.readouterr().err

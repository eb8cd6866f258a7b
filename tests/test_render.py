"""Pictures of the robot (biobiped_viz.render) from a short bag of a real run: the frames are
not blank, change as the robot moves, and the trunk's pixel row follows the hip height (from the side
camera); a framed run keeps the robot in the frame; videos and the filmstrip are written."""

from __future__ import annotations

import numpy as np
import pytest

PERIODS = 800      # 0.8 s of the 2 Hz excitation: the robot squats and rises


@pytest.fixture(scope="module")
def short_run(tmp_path_factory):
    from biobiped_bringup.configs import controller_config
    from biobiped_bringup.pipeline import run_in_process
    from biobiped_data.runs import load_run
    from biobiped_model.config import load_plant_config
    from biobiped_planning.excitation import excitation

    config = load_plant_config()
    bag = tmp_path_factory.mktemp("render") / "bag"
    run_in_process(config, excitation(config, 2.0, 2), controller_config(None, "pd", []), PERIODS, bag, "render")
    return config, bag, load_run(bag)


@pytest.fixture(scope="module")
def renderer(short_run):
    from biobiped_viz.render import RobotRenderer

    r = RobotRenderer(short_run[0], 320, 240)
    yield r
    r.close()


def test_frames_show_the_robot_move_and_the_trunk_follow_the_hip_height(short_run, renderer):
    from biobiped_viz.render import CAMERAS

    _, _, run = short_run
    t = (run.stamps - run.stamps[0]) * 1e-9
    times = np.linspace(0.0, t[-1], 12)
    renderer.camera.azimuth, renderer.camera.elevation = CAMERAS["side"]     # a pixel row is a height
    renderer.frame_run(run)
    frames, rows = [], []
    for frame in renderer.run_frames(run, times):
        frames.append(frame)
        trunk = renderer.masks(["trunk"])["trunk"]
        assert trunk.sum() > 50, "the trunk is in the picture"
        rows.append(float(np.nonzero(trunk)[0].mean()))
    rows = np.array(rows)
    assert all(f.shape == (240, 320, 3) for f in frames)
    assert all(f.std() > 10 for f in frames), "not blank"
    assert all(np.abs(a.astype(int) - b).mean() > 0.05 for a, b in zip(frames, frames[1:], strict=False)), \
        "each frame differs from the last while the robot moves"
    heights = np.array([run.height[np.searchsorted(t, w).clip(0, t.size - 1)] for w in times])
    assert np.ptp(heights) > 0.02, "the run moves the hip"
    # higher hip, smaller row index: strongly anti-correlated and the right scale
    assert np.corrcoef(heights, rows)[0, 1] < -0.95
    pixels_per_m = -np.polyfit(heights, rows, 1)[0]
    assert 100 < pixels_per_m < 1000, pixels_per_m


def test_a_framed_run_keeps_the_robot_inside_shows_a_textured_floor_both_feet_and_its_labels(short_run):
    from biobiped_viz.render import RobotRenderer

    config, _, run = short_run
    r = RobotRenderer(config, 320, 240, samples=0)         # the default camera, 30 deg off the hip axis
    try:
        r.frame_run(run)
        t = (run.stamps - run.stamps[0]) * 1e-9
        for when in np.linspace(0.0, t[-1], 16):
            frame = next(r.run_frames(run, [when]))
            masks = r.masks(["trunk", "floor"])
            trunk = masks["trunk"]
            assert trunk.sum() > 50, f"the trunk is in the picture at {when:.2f} s"
            edges = trunk[0].any() or trunk[-1].any() or trunk[:, 0].any() or trunk[:, -1].any()
            assert not edges, f"the trunk touches the frame's edge at {when:.2f} s"
            # the checker's squares (grey 0.8 and 0.6, 51 levels apart) under the same light: the
            # floor's pixels vary by more than 10 levels (an untextured plane: its shading only)
            luminance = frame.astype(float).mean(axis=2)[masks["floor"]]
            assert masks["floor"].sum() > 1000 and luminance.std() > 10.0, luminance.std()
        stance = int(np.flatnonzero(run.in_contact[:, 0] & run.in_contact[:, 1])[0])
        next(r.run_frames(run, [t[stance]]))
        feet = r.masks(["left_foot", "right_foot"])
        assert feet["left_foot"].sum() > 10 and feet["right_foot"].sum() > 10, \
            {k: int(v.sum()) for k, v in feet.items()}
        # the labels: the run's name at the top left, its sim time at the top right, white on dark
        plain = next(r.run_frames(run, [0.5]))
        named = next(r.run_frames(run, [0.5], label="open loop", clock=True))
        changed = np.any(plain != named, axis=2)
        rows, cols = np.nonzero(changed)
        assert rows.max() < 240 // 6, "drawn along the top only"
        # anti-aliased 10-px glyphs: their cores over 200 in every channel, on the dark box (< 120)
        text = np.all(named > 200, axis=2) & changed
        box = np.all(named < 120, axis=2) & changed
        for half in (slice(0, 160), slice(160, 320)):
            assert text[:, half].sum() > 10 and box[:, half].sum() > 100, "text at the left and at the right"
        longer = next(r.run_frames(run, [0.5], label="model based positions", clock=True))
        assert np.any(longer[:, :160] != named[:, :160]), "the name drawn is the one given"
    finally:
        r.close()


def test_slack_cables_and_feet_in_contact_are_drawn_differently(short_run, renderer):
    _, _, run = short_run
    k = int(np.argmax(run.in_contact[:, 0]))
    state = (run.q[k], run.theta[k], float(run.height[k]), run.tendon_names)
    taut = renderer.frame(*state, np.zeros_like(run.slack[k]), run.in_contact[k], run.grf[k])
    slack = renderer.frame(*state, np.ones_like(run.slack[k]), run.in_contact[k], run.grf[k])
    free = renderer.frame(*state, np.zeros_like(run.slack[k]), (False, False), (0.0, 0.0))
    assert np.abs(taut.astype(int) - slack).sum() > 0, "slack cables look different"
    assert np.abs(taut.astype(int) - free).sum() > 0, "contact (red points, GRF arrow) is visible"


def test_videos_gifs_and_the_filmstrip_are_written_and_bad_spans_refused(short_run, renderer, tmp_path):
    from biobiped_viz import render

    _, _, run = short_run
    times = render.frame_times(run, 0.1, 0.4, fps=20)
    assert render.write_video(renderer.run_frames(run, times), tmp_path / "a.mp4", 20) == len(times) == 6
    assert (tmp_path / "a.mp4").stat().st_size > 1000
    from PIL import Image

    assert render.write_video(renderer.run_frames(run, times), tmp_path / "a.gif", 20) == 6
    assert Image.open(tmp_path / "a.gif").n_frames == 6
    with pytest.raises(ValueError, match="not inside the run"):
        render.frame_times(run, 5.0, 6.0)
    with pytest.raises(ValueError, match=".mp4 or .gif"):
        render.write_video(iter([]), tmp_path / "a.avi")
    path = render.filmstrip(renderer, {"run": run}, 2.0, tmp_path / "film.png", cycle=0, snapshots=4)
    assert Image.open(path).size[0] > 400


def test_the_render_command_writes_a_video_and_the_keyframes_picture(short_run, tmp_path):
    from biobiped_bringup.cli import main

    _, bag, _ = short_run
    assert main(["render", str(bag), "--out", str(tmp_path / "v.mp4"), "--to", "0.2", "--size", "160", "120"]) == 0
    assert (tmp_path / "v.mp4").stat().st_size > 500
    assert main(["render", "--keyframes", str(tmp_path / "k.png"), "--size", "160", "120"]) == 0
    assert main(["render", str(bag), "--from", "9"]) == 2          # outside the run: a clear error
    assert main(["render", str(bag), "--camera", "top", "--to", "0.1"]) == 2     # no such camera preset
    assert main(["render"]) == 2

"""Pictures of the robot (biobiped_bringup.render) from a short bag of a real run: the frames are
not blank, change as the robot moves, and the trunk's pixel row follows the hip height (the side
camera is fixed); videos and the filmstrip are written."""

from __future__ import annotations

import numpy as np
import pytest

PERIODS = 800      # 0.8 s of the 2 Hz excitation: the robot squats and rises


@pytest.fixture(scope="module")
def short_run(tmp_path_factory):
    from biobiped_bringup.runs import load_run
    from biobiped_bringup.study import controller_config, run_in_process
    from biobiped_model.config import load_plant_config
    from biobiped_planning.excitation import excitation
    from biobiped_sim.plant import Plant

    config = load_plant_config()
    bag = tmp_path_factory.mktemp("render") / "bag"
    run_in_process(config, excitation(Plant(config), 2.0, 2), controller_config(None, "pd", []), PERIODS, bag, "render")
    return config, bag, load_run(bag)


@pytest.fixture(scope="module")
def renderer(short_run):
    from biobiped_bringup.render import RobotRenderer

    r = RobotRenderer(short_run[0], 320, 240)
    yield r
    r.close()


def trunk_row(image: np.ndarray) -> float:
    """Mean pixel row of the trunk's blue (the only such colour in the scene)."""
    rgb = image.astype(int)
    blue = (rgb[..., 2] > 140) & (rgb[..., 2] - rgb[..., 0] > 50) & (rgb[..., 1] < 200)
    assert blue.sum() > 50, "the trunk is in the picture"
    return float(np.nonzero(blue)[0].mean())


def test_frames_show_the_robot_move_and_the_trunk_follow_the_hip_height(short_run, renderer):
    _, _, run = short_run
    t = (run.stamps - run.stamps[0]) * 1e-9
    times = np.linspace(0.0, t[-1], 12)
    frames = list(renderer.run_frames(run, times))
    assert all(f.shape == (240, 320, 3) for f in frames)
    assert all(f.std() > 10 for f in frames), "not blank"
    assert all(np.abs(a.astype(int) - b).mean() > 0.05 for a, b in zip(frames, frames[1:], strict=False)), \
        "each frame differs from the last while the robot moves"
    heights = np.array([run.height[np.searchsorted(t, w).clip(0, t.size - 1)] for w in times])
    rows = np.array([trunk_row(f) for f in frames])
    assert np.ptp(heights) > 0.02, "the run moves the hip"
    # higher hip, smaller row index: strongly anti-correlated and the right scale
    assert np.corrcoef(heights, rows)[0, 1] < -0.95
    pixels_per_m = -np.polyfit(heights, rows, 1)[0]
    assert 100 < pixels_per_m < 1000, pixels_per_m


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
    from biobiped_bringup import render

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
    assert main(["render"]) == 2

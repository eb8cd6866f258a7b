"""Rendering speed: frames per second of a 640x480 video of a run, against MuJoCo's bare
offscreen render of the same model and size in the same run, and the wall time of a 10-cycle video.

    scripts/run.sh python bench/render.py [--cycles 10]

The run: the 2 Hz open-loop excitation in process (no ROS), written to a temporary bag and read
back as the study's report reads it. Timed: ``render.write_video`` of every frame at 30 fps
(state set, scene, render, H.264 encode) with the videos' multisampling (render.VIDEO_SAMPLES) and
with the stills' (render.STILL_SAMPLES), and, as the baseline, ``mujoco.Renderer.render`` of a
fixed state (the renderer's default scene flags) as many times; and the same video undressed —
no sky, the floor one flat grey, no labels (the pictures before the scene was dressed) — to
show what the scene, the framing and the labels cost a frame.
"""

from __future__ import annotations

import argparse
import os
import pathlib
import tempfile
import time

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco

from biobiped_bringup.configs import controller_config
from biobiped_bringup.pipeline import run_in_process
from biobiped_data.runs import load_run
from biobiped_model.config import load_plant_config
from biobiped_planning.excitation import excitation
from biobiped_viz import render


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cycles", type=int, default=10)
    args = parser.parse_args()
    config = load_plant_config()
    with tempfile.TemporaryDirectory() as tmp:
        tmp = pathlib.Path(tmp)
        periods = int(args.cycles / 2.0 / config.simulation.control_period)
        run_in_process(config, excitation(config, 2.0, args.cycles), controller_config(None, "pd", []), periods,
                       tmp / "bag", "bench")
        run = load_run(tmp / "bag")
        renderer = render.RobotRenderer(config, samples=render.STILL_SAMPLES)
        times = render.frame_times(run)
        start = time.perf_counter()
        render.write_video(renderer.run_frames(run, times), tmp / "still_samples.mp4")
        still = time.perf_counter() - start
        renderer.set_samples(render.VIDEO_SAMPLES)
        renderer.frame_run(run)
        start = time.perf_counter()
        n = render.write_video(renderer.run_frames(run, times, label="open loop", clock=True), tmp / "run.mp4")
        video = time.perf_counter() - start
        plain = render.RobotRenderer(config, samples=render.VIDEO_SAMPLES)
        plain.skybox = False
        floor = plain.model.geom("floor").id
        plain.model.geom_matid[floor] = -1
        plain.model.geom_rgba[floor] = (0.85, 0.85, 0.8, 1.0)
        plain.frame_run(run)
        start = time.perf_counter()
        render.write_video(plain.run_frames(run, times), tmp / "plain.mp4")
        undressed = time.perf_counter() - start
        plain.close()
        bare = mujoco.Renderer(renderer.model, render.HEIGHT, render.WIDTH)
        data = mujoco.MjData(renderer.model)
        mujoco.mj_resetDataKeyframe(renderer.model, data, 0)
        mujoco.mj_forward(renderer.model, data)
        start = time.perf_counter()
        for _ in range(n):
            bare.update_scene(data, renderer.camera)
            bare.render()
        baseline = time.perf_counter() - start
        renderer.close()
        bare.close()
    print(f"{args.cycles}-cycle video ({n} frames, {render.WIDTH}x{render.HEIGHT}, 30 fps): {video:.1f} s, "
          f"{n / video:.1f} frames/s (aim: the 10-cycle video <= 30 s); {render.VIDEO_SAMPLES} multisamples")
    print(f"the same undressed (no sky, a flat floor, no labels): {undressed:.1f} s, {n / undressed:.1f} frames/s; "
          f"ratio dressed / undressed {video / undressed:.2f} (aim <= 1.5)")
    print(f"the same with {render.STILL_SAMPLES} multisamples (the filmstrip's): {still:.1f} s; ratio "
          f"{still / video:.2f}")
    print(f"bare mujoco.Renderer, same model and size, shadows and reflections on: {n / baseline:.1f} frames/s; "
          f"ratio video / bare {baseline / video:.2f}")


if __name__ == "__main__":
    main()

"""Rendering speed (issue 16): frames per second of a 640x480 video of a run, against MuJoCo's bare
offscreen render of the same model and size in the same run, and the wall time of a 10-cycle video.

    scripts/run.sh python bench/render.py [--cycles 10]

The run: the 2 Hz open-loop excitation in process (no ROS), written to a temporary bag and read
back as the study's report reads it. Timed: ``render.write_video`` of every frame at 30 fps
(state set, scene, render, H.264 encode) with the videos' multisampling (render.VIDEO_SAMPLES) and
with the stills' (render.STILL_SAMPLES), and, as the baseline, ``mujoco.Renderer.render`` of a
fixed state (the renderer's default scene flags) as many times.
"""

from __future__ import annotations

import argparse
import os
import pathlib
import tempfile
import time

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco

from biobiped_bringup import render
from biobiped_bringup.runs import load_run
from biobiped_bringup.study import controller_config, run_in_process
from biobiped_model.config import load_plant_config
from biobiped_planning.excitation import excitation
from biobiped_sim.plant import Plant


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cycles", type=int, default=10)
    args = parser.parse_args()
    config = load_plant_config()
    with tempfile.TemporaryDirectory() as tmp:
        tmp = pathlib.Path(tmp)
        periods = int(args.cycles / 2.0 / config.simulation.control_period)
        run_in_process(config, excitation(Plant(config), 2.0, args.cycles), controller_config(None, "pd", []), periods,
                       tmp / "bag", "bench")
        run = load_run(tmp / "bag")
        renderer = render.RobotRenderer(config, samples=render.STILL_SAMPLES)
        times = render.frame_times(run)
        start = time.perf_counter()
        render.write_video(renderer.run_frames(run, times), tmp / "still_samples.mp4")
        still = time.perf_counter() - start
        renderer.set_samples(render.VIDEO_SAMPLES)
        start = time.perf_counter()
        n = render.write_video(renderer.run_frames(run, times), tmp / "run.mp4")
        video = time.perf_counter() - start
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
    print(f"the same with {render.STILL_SAMPLES} multisamples (the filmstrip's): {still:.1f} s; ratio "
          f"{still / video:.2f}")
    print(f"bare mujoco.Renderer, same model and size, shadows and reflections on: {n / baseline:.1f} frames/s; "
          f"ratio video / bare {baseline / video:.2f}")


if __name__ == "__main__":
    main()

"""Pictures of the robot from a run: frames, videos, and the paper's Fig. 3 filmstrip.

MuJoCo's offscreen renderer draws the plant's own model (the MJCF the sim runs) in the state a
bag recorded: joint angles, motor angles and the trunk height from the run's samples
(:func:`biobiped_data.runs.load_run`), from a fixed camera (:data:`CAMERAS`: by default 30 deg off
the hip axis, so both legs read) that :meth:`RobotRenderer.frame_run` places from the run's own
poses, so the whole robot stays inside the frame throughout. Each video frame can carry the run's
name and its sim time (:func:`annotate`).
Cables are MuJoCo's spatial tendons: orange while taut, grey and thin while slack (the run's
``/biobiped/tendon_states``); a foot in contact has its contact points red and an arrow of its
ground reaction force (``/biobiped/contacts``; 0.25 m per body weight), standing beside the foot.

Where no display exists MuJoCo needs EGL (``MUJOCO_GL=egl``, set by scripts/env.sh and here
before MuJoCo is first imported); without a GL context :class:`RenderUnavailable` says why, and
the study writes its report without pictures. Videos are MP4 (H.264, the ffmpeg inside the
imageio-ffmpeg wheel) or GIF (Pillow), by the file's suffix.
"""

from __future__ import annotations

import os
import pathlib
from collections.abc import Iterable

import numpy as np

from biobiped_viz.errors import VizError

os.environ.setdefault("MUJOCO_GL", "egl")     # before mujoco is imported anywhere in this process

WIDTH, HEIGHT = 640, 480
FPS = 30
#: multisampling of the offscreen buffer: stills (the filmstrip) at MuJoCo's default of 4 samples a
#: pixel; video frames at 1 (none) — on a software renderer (Mesa's llvmpipe) 4x multisampling took
#: 2.5x the CPU per frame (35 vs 14 ms at 640x480, ``scripts/run.sh python bench/render.py``), and a
#: moving robot's stair-stepped edges matter less than in a still
STILL_SAMPLES, VIDEO_SAMPLES = 4, 0
#: libx264's speed preset for the videos. The study writes three (each run, and both side by side) while
#: it draws them, on two cores: ``ultrafast`` encoded those 5-s videos in 0.85 s (4.5 MB), ``veryfast``
#: in 1.9 s (1.8 MB), ``medium`` (ffmpeg's default) ~5 ms a frame; at the quality set (CRF 15) the
#: picture is the same to the eye, the files larger
X264_PRESET = "ultrafast"
TAUT_RGBA = (0.95, 0.6, 0.1, 1.0)
SLACK_RGBA = (0.55, 0.55, 0.55, 0.5)
CONTACT_RGBA = (1.0, 0.1, 0.1, 1.0)
FREE_RGBA = (0.35, 0.35, 0.35, 1.0)
ARROW_PER_WEIGHT = 0.25       # m of arrow per body weight of vertical GRF
GRF_OFFSET = 0.07             # m: the arrow stands this far outside its foot (away from the midplane), not over it
#: camera presets, (azimuth, elevation) in degrees: ``oblique`` looks 30 deg off the hip axis, so the
#: right leg does not hide behind the left; ``side`` along it (a pixel row is a height); ``front``
CAMERAS = {"oblique": (120.0, -10.0), "side": (90.0, -8.0), "front": (180.0, -6.0)}
FRAME_MARGIN = 1.12           # the robot's extent in the frame, times this


class RenderUnavailable(VizError, RuntimeError):
    """No OpenGL context could be made (no EGL, no display)."""


class PosedModel:
    """The plant's compiled model (the MJCF the sim runs) put into a recorded state: joint angles,
    motor angles and the trunk height (the rig's slide). The renderer and the live view's scene
    draw from it."""

    def __init__(self, config):
        import mujoco  # noqa: PLC0415

        from biobiped_sim.model import compile_model  # noqa: PLC0415

        self.mujoco = mujoco
        self.model, self.index, _ = compile_model(config)
        self.data = mujoco.MjData(self.model)
        m = self.model
        self.points = {m.site(i).name: i for i in range(m.nsite)}
        mujoco.mj_resetDataKeyframe(m, self.data, 0)
        mujoco.mj_forward(m, self.data)
        slide = float(self.data.qpos[self.index.base_qpos]) if self.index.base_qpos is not None else 0.0
        self.base_z0 = float(self.data.site_xpos[self.points["base"]][2]) - slide   # hip height at slide 0

    def pose(self, q: np.ndarray, theta: np.ndarray, hip_height: float) -> None:
        """Positions of every body, site and cable path for this state (``mj_fwdPosition``; no dynamics)."""
        d = self.data
        d.qpos[self.index.joint_qpos] = q
        d.qpos[self.index.motor_qpos] = theta
        if self.index.base_qpos is not None:
            d.qpos[self.index.base_qpos] = hip_height - self.base_z0
        self.mujoco.mj_fwdPosition(self.model, d)


class RobotRenderer(PosedModel):
    """The plant's model drawn in given states from a fixed camera (:data:`CAMERAS`)."""

    skybox = True       # the sky gradient behind the robot (bench/render.py draws without, to compare)

    def __init__(self, config, width: int = WIDTH, height: int = HEIGHT, samples: int = STILL_SAMPLES,
                 camera: str = "oblique"):
        if camera not in CAMERAS:
            raise ValueError(f"camera {camera!r}: valid are {', '.join(CAMERAS)}")
        super().__init__(config)
        self.size = (height, width)
        self.renderer = None
        self.set_samples(samples)
        self.camera = self.mujoco.MjvCamera()
        self.camera.lookat[:] = (0.0, 0.0, 0.47)
        self.camera.distance = 1.5
        self.camera.azimuth, self.camera.elevation = CAMERAS[camera]
        m = self.model
        self.tendons = {m.tendon(i).name: i for i in range(m.ntendon)}
        self.width0 = m.tendon_width.copy()
        self.mass = float(m.body_subtreemass[0]) * 9.81

    def frame_run(self, runs, aspect: float | None = None, every: int = 20) -> None:
        """Places the camera (its view direction kept) so that the robot of every run of ``runs``
        (:class:`biobiped_data.runs.Run`; one run, or several drawn side by side at one scale) is
        inside the frame at every ``every``-th sample, the floor at its feet in view; ``aspect``
        (width / height) of the part of the frame that must hold it, the whole frame by default."""
        mujoco, m, d = self.mujoco, self.model, self.data
        runs = [runs] if hasattr(runs, "q") else list(runs)
        solid = [g for g in range(m.ngeom) if m.geom_type[g] != mujoco.mjtGeom.mjGEOM_PLANE]
        box = m.geom_aabb[solid]                  # each geom's box in its own frame: centre, half sizes
        signs = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float)
        local = box[:, None, :3] + signs[None] * box[:, None, 3:]
        lo, hi = np.full(3, np.inf), np.full(3, -np.inf)
        for run in runs:
            for k in range(0, len(run.q), max(1, every)):
                self.pose(run.q[k], run.theta[k], float(run.height[k]))
                rot = d.geom_xmat[solid].reshape(-1, 3, 3)
                world = d.geom_xpos[solid][:, None, :] + np.einsum("nij,nkj->nki", rot, local)
                lo = np.minimum(lo, world.reshape(-1, 3).min(axis=0))
                hi = np.maximum(hi, world.reshape(-1, 3).max(axis=0))
        lo[2] = min(lo[2], 0.0)                                   # the floor under the feet
        az, el = np.radians(self.camera.azimuth), np.radians(self.camera.elevation)
        forward = np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
        right = np.array([np.sin(az), -np.cos(az), 0.0])
        up = np.cross(right, forward)
        centre = 0.5 * (lo + hi)
        rel = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])]) - centre
        tan = np.tan(np.radians(m.vis.global_.fovy) / 2)
        aspect = aspect or self.size[1] / self.size[0]
        # each corner of the robot's box inside the view cone, with the margin: a corner nearer the
        # camera than the centre (rel @ forward < 0) needs the camera further back
        need = np.maximum(np.abs(rel @ up) / tan, np.abs(rel @ right) / (tan * aspect)) * FRAME_MARGIN - rel @ forward
        self.camera.lookat[:] = centre
        self.camera.distance = float(need.max())

    def set_samples(self, samples: int) -> None:
        """Draws from now on with ``samples`` multisamples a pixel (0 or 1: none); a new GL context."""
        mujoco, quality = self.mujoco, self.model.vis.quality
        if self.renderer is not None:
            self.renderer.close()
            self.renderer = None
        given, quality.offsamples = quality.offsamples, max(0, int(samples))
        try:
            self.renderer = mujoco.Renderer(self.model, *self.size)
        except Exception as err:  # noqa: BLE001 -- any GL failure means the same to the caller
            raise RenderUnavailable(f"no OpenGL context (MUJOCO_GL={os.environ.get('MUJOCO_GL', '')!r}): {err}") from None
        finally:
            quality.offsamples = given

    def close(self) -> None:
        if self.renderer is not None:
            self.renderer.close()
            self.renderer = None

    def frame(self, q: np.ndarray, theta: np.ndarray, hip_height: float, tendon_names=(), slack=(),
              in_contact=(False, False), grf=(0.0, 0.0)) -> np.ndarray:
        """An RGB image (HEIGHT, WIDTH, 3) of the robot in this state."""
        m, d = self.model, self.data
        self.pose(q, theta, hip_height)
        for name, is_slack in zip(tendon_names, slack, strict=False):
            i = self.tendons.get(name)
            if i is not None:
                m.tendon_rgba[i] = SLACK_RGBA if is_slack else TAUT_RGBA
                m.tendon_width[i] = self.width0[i] * (0.5 if is_slack else 1.0)
        arrows = []
        for side, touching, force in zip(("left", "right"), in_contact, grf, strict=True):
            for point in ("heel", "toe"):
                m.site_rgba[self.points[f"{side}_{point}"]] = CONTACT_RGBA if touching else FREE_RGBA
            if touching and force > 0:
                at = 0.5 * (d.site_xpos[self.points[f"{side}_heel"]] + d.site_xpos[self.points[f"{side}_toe"]])
                at = np.array([at[0], at[1] + np.sign(at[1]) * GRF_OFFSET, 0.0])
                arrows.append((at, at + [0.0, 0.0, ARROW_PER_WEIGHT * force / self.mass]))
        return self._draw(arrows)

    def keyframe(self, name: str) -> np.ndarray:
        """An RGB image of the model in a standing keyframe (``q_flex``, ``q_ex``), every cable taut-coloured."""
        mujoco, m = self.mujoco, self.model
        mujoco.mj_resetDataKeyframe(m, self.data, m.key(name).id)
        mujoco.mj_forward(m, self.data)
        m.tendon_rgba[:] = TAUT_RGBA
        for side in ("left", "right"):
            for point in ("heel", "toe"):
                m.site_rgba[self.points[f"{side}_{point}"]] = CONTACT_RGBA
        return self._draw([])

    def _draw(self, arrows) -> np.ndarray:
        mujoco = self.mujoco
        self.renderer.update_scene(self.data, self.camera)
        scene = self.renderer.scene
        for flag in (mujoco.mjtRndFlag.mjRND_SHADOW, mujoco.mjtRndFlag.mjRND_REFLECTION):
            scene.flags[flag] = False           # 4x the frame rate on a software renderer
        scene.flags[mujoco.mjtRndFlag.mjRND_SKYBOX] = self.skybox
        for start, end in arrows:
            if scene.ngeom < scene.maxgeom:
                geom = scene.geoms[scene.ngeom]
                mujoco.mjv_initGeom(geom, mujoco.mjtGeom.mjGEOM_ARROW, np.zeros(3), np.zeros(3), np.zeros(9),
                                    np.array([0.1, 0.8, 0.2, 1.0], np.float32))
                mujoco.mjv_connector(geom, mujoco.mjtGeom.mjGEOM_ARROW, 0.012, start, end)
                scene.ngeom += 1
        return self.renderer.render().copy()

    def masks(self, names: Iterable[str]) -> dict[str, np.ndarray]:
        """Which pixels each named geom covers in the state last drawn (MuJoCo's segmentation
        rendering, from the same camera): a bool (HEIGHT, WIDTH) array by name."""
        mujoco, r = self.mujoco, self.renderer
        r.enable_segmentation_rendering()
        try:
            r.update_scene(self.data, self.camera)
            seg = r.render()
        finally:
            r.disable_segmentation_rendering()
        geoms = seg[..., 1] == int(mujoco.mjtObj.mjOBJ_GEOM)
        return {name: geoms & (seg[..., 0] == self.model.geom(name).id) for name in names}

    def run_frames(self, run, times: Iterable[float], label: str | None = None,
                   clock: bool = False) -> Iterable[np.ndarray]:
        """Frames of a run (:class:`biobiped_data.runs.Run`) at the given times [s from its start];
        with ``label`` the run's name on each, with ``clock`` its sim time (:func:`annotate`)."""
        t = (run.stamps - run.stamps[0]) * 1e-9
        for when in times:
            k = int(np.clip(np.searchsorted(t, when), 0, t.size - 1))
            image = self.frame(run.q[k], run.theta[k], float(run.height[k]), run.tendon_names, run.slack[k],
                               run.in_contact[k], run.grf[k])
            yield annotate(image, label, t[k] if clock else None) if label or clock else image


def annotate(image: np.ndarray, label: str | None = None, time: float | None = None) -> np.ndarray:
    """``image`` with ``label`` at its top left and ``t = <time> s`` at its top right, white on a
    dark box (Pillow's own font, a 24th of the image's height)."""
    from PIL import Image, ImageDraw, ImageFont  # noqa: PLC0415

    picture = Image.fromarray(image)
    draw = ImageDraw.Draw(picture, "RGBA")
    font = ImageFont.load_default(size=max(10, image.shape[0] // 24))
    pad = max(4, image.shape[0] // 60)
    for text, anchor, xy in ((label, "la", (pad, pad)),
                             (None if time is None else f"t = {time:5.2f} s", "ra", (image.shape[1] - pad, pad))):
        if text:
            box = draw.textbbox(xy, text, font=font, anchor=anchor)
            draw.rectangle((box[0] - pad // 2, box[1] - pad // 2, box[2] + pad // 2, box[3] + pad // 2),
                           fill=(0, 0, 0, 150))
            draw.text(xy, text, font=font, fill=(255, 255, 255, 255), anchor=anchor)
    return np.asarray(picture)


def frame_times(run, start: float = 0.0, stop: float | None = None, fps: float = FPS) -> np.ndarray:
    """Video frame times [s] within the run (``stop`` None: its end)."""
    end = (run.stamps[-1] - run.stamps[0]) * 1e-9
    stop = end if stop is None else min(stop, end)
    if not 0.0 <= start < stop:
        raise ValueError(f"render: the span {start:g}..{stop:g} s is not inside the run (0..{end:.3f} s)")
    return start + np.arange(int(np.floor((stop - start) * fps + 1e-9))) / fps     # [start, stop)


class VideoWriter:
    """One video file, written a frame at a time as frames come: MP4 (``.mp4``; H.264 by the ffmpeg
    inside the imageio-ffmpeg wheel, which encodes in its own process while this one draws the next
    frame) or GIF (``.gif``; Pillow, kept until :meth:`close`)."""

    def __init__(self, path: str | pathlib.Path, fps: float = FPS):
        self.path = pathlib.Path(path)
        self.fps = fps
        self.frames = 0
        suffix = self.path.suffix.lower()
        if suffix not in (".mp4", ".gif"):
            raise ValueError(f"render: {self.path.name}: write .mp4 or .gif")
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._gif: list | None = [] if suffix == ".gif" else None
        self._pipe = None

    def add(self, frame: np.ndarray) -> None:
        if self._gif is not None:
            from PIL import Image  # noqa: PLC0415

            self._gif.append(Image.fromarray(frame))
        else:
            if self._pipe is None:
                import imageio_ffmpeg  # noqa: PLC0415

                self._pipe = imageio_ffmpeg.write_frames(
                    str(self.path), (frame.shape[1], frame.shape[0]), fps=self.fps, codec="libx264",
                    pix_fmt_out="yuv420p", macro_block_size=8, quality=7, output_params=["-preset", X264_PRESET])
                self._pipe.send(None)
            self._pipe.send(np.ascontiguousarray(frame))
        self.frames += 1

    def close(self) -> int:
        """Finishes the file; the number of frames. No frame: nothing is written, ValueError."""
        if not self.frames:
            raise ValueError("render: no frames")
        if self._gif is not None:
            images, self._gif = self._gif, []
            images[0].save(self.path, save_all=True, append_images=images[1:], duration=int(round(1000 / self.fps)),
                           loop=0)
        elif self._pipe is not None:
            pipe, self._pipe = self._pipe, None
            pipe.close()
        return self.frames


def write_video(frames: Iterable[np.ndarray], path: str | pathlib.Path, fps: float = FPS) -> int:
    """Writes MP4 (``.mp4``) or GIF (``.gif``); returns the number of frames."""
    writer = VideoWriter(path, fps)
    for f in frames:
        writer.add(f)
    return writer.close()


def filmstrip(renderer: RobotRenderer, runs: dict, frequency: float, path: str | pathlib.Path,
              cycle: int = 1, snapshots: int = 8) -> pathlib.Path:
    """The paper's Fig. 3 for each run: snapshots of the robot over one hop cycle (``cycle``, from
    0) and the left foot's vertical GRF beneath them, the snapshot instants marked on it."""
    import matplotlib  # noqa: PLC0415

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415

    period = 1.0 / frequency
    instants = cycle * period + np.arange(snapshots) * period / snapshots
    renderer.frame_run(list(runs.values()), aspect=0.6 * renderer.size[1] / renderer.size[0])   # the crop below
    fig, axes = plt.subplots(2 * len(runs), snapshots, figsize=(2.0 * snapshots, 4.4 * len(runs)),
                             gridspec_kw={"height_ratios": [3, 1.4] * len(runs)})
    axes = np.atleast_2d(axes)
    for r, (label, run) in enumerate(runs.items()):
        for k, image in enumerate(renderer.run_frames(run, instants)):
            ax = axes[2 * r, k]
            crop = image[:, image.shape[1] // 5: 4 * image.shape[1] // 5]
            ax.imshow(crop)
            ax.set_xticks([])
            ax.set_yticks([])
            ax.set_title(f"{instants[k] - cycle * period:.3f} s", fontsize=8)
        axes[2 * r, 0].set_ylabel(label, fontsize=11, fontweight="bold")
        gs = axes[2 * r + 1, 0].get_gridspec()
        for ax in axes[2 * r + 1]:
            ax.remove()
        grf_ax = fig.add_subplot(gs[2 * r + 1, :])
        t = (run.stamps - run.stamps[0]) * 1e-9
        window = (t >= cycle * period) & (t <= (cycle + 1) * period)
        grf_ax.plot(t[window] - cycle * period, run.grf[window, 0], color="tab:blue")
        for when in instants:
            grf_ax.axvline(when - cycle * period, color="0.6", lw=0.8, ls="--")
        grf_ax.set_xlim(0, period)
        grf_ax.set_ylabel("left GRF z [N]")
        grf_ax.set_xlabel(f"time in cycle {cycle + 1} [s]")
    fig.tight_layout()
    path = pathlib.Path(path)
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path

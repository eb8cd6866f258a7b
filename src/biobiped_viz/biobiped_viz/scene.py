"""The robot as a 3-D scene in Foxglove's own schema (``foxglove_msgs/msg/SceneUpdate``, ROS 2 CDR):
what the sim's bags, the in-process study's bags and the live view (``biobiped view``) carry on
``/biobiped/scene``, so Foxglove's 3-D panel shows the robot move, live or from a bag.

One entity ``biobiped1`` in the frame ``world`` (z up, the ground at z = 0): the trunk a cube; per
leg a line strip hip - knee - ankle - toe, red while the foot is in contact, with the foot's ground
reaction force as a green arrow (0.25 m per body weight, as in the rendered videos); each cable a
line along its MuJoCo path, orange taut, grey and thin slack. Positions come from a MuJoCo
``MjData`` of the plant's compiled model: the sim's own (its bag draws the simulated robot) or
:class:`biobiped_viz.render.PosedModel`'s, posed from recorded states (the live view).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np

from biobiped_data.bag_writer import typestore
from biobiped_data.topics import SCENE_TOPIC
from biobiped_sim.hooks import SCENE_RATE, scene_periods
from biobiped_viz.foxglove_msgs import SCENE_TYPE

__all__ = ["SCENE_RATE", "SCENE_TOPIC", "SCENE_TYPE", "RobotScene", "scene_periods"]

TAUT = (0.95, 0.6, 0.1, 1.0)
SLACK = (0.55, 0.55, 0.55, 0.6)
CONTACT = (1.0, 0.15, 0.15, 1.0)
LEG = (0.5, 0.5, 0.55, 1.0)
TRUNK = (0.3, 0.45, 0.7, 1.0)
GRF = (0.1, 0.75, 0.2, 1.0)
TRUNK_SIZE = (0.12, 0.25, 0.2)     # m, drawn (the trunk's inertia is the model's, not this box's)
METRES_PER_WEIGHT = 0.25           # GRF arrow length per body weight
SIDES = ("left", "right")


class RobotScene:
    """Builds and serializes the scene of one compiled plant model (``mujoco.MjModel``)."""

    def __init__(self, model, store=None) -> None:
        import mujoco  # noqa: PLC0415

        self.store = store if store is not None else typestore()
        self.types = self.store.types
        m = self.model = model
        wrap_site = mujoco.mjtWrap.mjWRAP_SITE
        self.cables = [(m.tendon(i).name, int(m.tendon_adr[i]), int(m.tendon_num[i])) for i in range(m.ntendon)
                       if m.wrap_type[m.tendon_adr[i]] == wrap_site]
        self.cable_sites = {name: [int(m.wrap_objid[adr + k]) for k in range(num)] for name, adr, num in self.cables}
        self.trunk = m.body("trunk").id
        self.chains = {side: [m.body(f"{side}_{segment}").id for segment in ("thigh", "shank", "foot")]
                       for side in SIDES}
        self.toe = {side: m.site(f"{side}_toe").id for side in SIDES}
        self.weight = float(m.body_subtreemass[0]) * 9.81

    # ------------------------------------------------------------------ building
    def message(self, data, slack: Mapping[str, bool] | None = None, in_contact: Sequence[bool] = (False, False),
                grf: np.ndarray | None = None, stamp_ns: int = 0):
        """The scene (a rosbags ``foxglove_msgs/msg/SceneUpdate``) of ``data``'s positions.

        Args:
            data: MjData of this model, positions computed (after a step, or ``mj_fwdPosition``).
            slack: cable name -> slack; cables not named are drawn taut.
            in_contact: per foot (left, right).
            grf: per foot the ground reaction force (2, 3) [N], world frame; None: no arrows.
            stamp_ns: the state's sim time.
        """
        T = self.types
        Point, Color = T["geometry_msgs/msg/Point"], T["foxglove_msgs/msg/Color"]
        Pose, Quaternion = T["geometry_msgs/msg/Pose"], T["geometry_msgs/msg/Quaternion"]
        Line = T["foxglove_msgs/msg/LinePrimitive"]
        slack = slack or {}
        identity = Quaternion(x=0.0, y=0.0, z=0.0, w=1.0)
        origin = Pose(position=Point(x=0.0, y=0.0, z=0.0), orientation=identity)
        no_indices = np.zeros(0, dtype=np.uint32)

        def point(p) -> object:
            return Point(x=float(p[0]), y=float(p[1]), z=float(p[2]))

        def color(rgba) -> object:
            return Color(r=rgba[0], g=rgba[1], b=rgba[2], a=rgba[3])

        def line(points, rgba, thickness) -> object:
            return Line(type=Line.LINE_STRIP, pose=origin, thickness=thickness, scale_invariant=False,
                        points=points, color=color(rgba), colors=[], indices=no_indices)

        lines, arrows = [], []
        for f, side in enumerate(SIDES):
            touching = bool(in_contact[f]) if f < len(in_contact) else False
            points = [point(data.xpos[b]) for b in self.chains[side]] + [point(data.site_xpos[self.toe[side]])]
            lines.append(line(points, CONTACT if touching else LEG, 0.025))
            if touching and grf is not None:
                arrow = self._arrow(data.site_xpos[self.toe[side]], np.asarray(grf[f], dtype=float))
                if arrow is not None:
                    arrows.append(arrow)
        for name, sites in self.cable_sites.items():
            is_slack = bool(slack.get(name, False))
            lines.append(line([point(data.site_xpos[s]) for s in sites], SLACK if is_slack else TAUT,
                              0.004 if is_slack else 0.007))
        w, x, y, z = (float(v) for v in data.xquat[self.trunk])
        trunk = T["foxglove_msgs/msg/CubePrimitive"](
            pose=Pose(position=point(data.xpos[self.trunk]), orientation=Quaternion(x=x, y=y, z=z, w=w)),
            size=T["geometry_msgs/msg/Vector3"](x=TRUNK_SIZE[0], y=TRUNK_SIZE[1], z=TRUNK_SIZE[2]),
            color=color(TRUNK))
        Time, Duration = T["builtin_interfaces/msg/Time"], T["builtin_interfaces/msg/Duration"]
        entity = T["foxglove_msgs/msg/SceneEntity"](
            timestamp=Time(sec=int(stamp_ns // 1_000_000_000), nanosec=int(stamp_ns % 1_000_000_000)),
            frame_id="world", id="biobiped1", lifetime=Duration(sec=0, nanosec=0), frame_locked=False,
            metadata=[], arrows=arrows, cubes=[trunk], spheres=[], cylinders=[], lines=lines, triangles=[],
            texts=[], models=[])
        return T[SCENE_TYPE](deletions=[], entities=[entity])

    def _arrow(self, at, force: np.ndarray):
        """An arrow from ``at`` along ``force``, 0.25 m per body weight (Foxglove's arrows point along +x)."""
        T = self.types
        size = float(np.linalg.norm(force))
        if not math.isfinite(size) or size < 1e-6:
            return None
        d = force / size
        # the rotation taking +x to d: axis x cross d, half angle
        axis = np.array([0.0, -d[2], d[1]])
        s = float(np.linalg.norm(axis))
        angle = math.atan2(s, float(d[0]))
        axis = axis / s if s > 1e-12 else np.array([0.0, 0.0, 1.0])
        h = math.sin(angle / 2)
        q = T["geometry_msgs/msg/Quaternion"](x=float(axis[0] * h), y=float(axis[1] * h), z=float(axis[2] * h),
                                               w=math.cos(angle / 2))
        length = METRES_PER_WEIGHT * size / self.weight
        return T["foxglove_msgs/msg/ArrowPrimitive"](
            pose=T["geometry_msgs/msg/Pose"](position=T["geometry_msgs/msg/Point"](
                x=float(at[0]), y=float(at[1]), z=float(at[2])), orientation=q),
            shaft_length=0.8 * length, shaft_diameter=0.01, head_length=0.2 * length, head_diameter=0.025,
            color=T["foxglove_msgs/msg/Color"](r=GRF[0], g=GRF[1], b=GRF[2], a=GRF[3]))

    def serialize(self, data, slack=None, in_contact=(False, False), grf=None, stamp_ns: int = 0) -> bytes:
        """:meth:`message` as ROS 2 CDR bytes."""
        return bytes(self.store.serialize_cdr(self.message(data, slack, in_contact, grf, stamp_ns), SCENE_TYPE))

    def from_readout(self, data, readout: np.ndarray, layout: Mapping[str, slice], structure_names: Sequence[str],
                     stamp_ns: int) -> bytes:
        """:meth:`serialize` with slack, contact and GRF from a plant read-out (biobiped_sim.readout)."""
        slack = dict(zip(structure_names, (bool(v) for v in readout[layout["tendon_slack"]]), strict=True))
        contact = [bool(v) for v in readout[layout["foot_in_contact"]]]
        grf = readout[layout["foot_force"]].reshape(2, 3)
        return self.serialize(data, slack, contact, grf, stamp_ns)

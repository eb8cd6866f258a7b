"""MJCF of BioBiped1, generated from the plant config.

What is in the model, and why:
- ``trunk`` on the rig's vertical guide (slide joint ``base_z``, qpos = hip height), or welded in the
  air (``simulation.base: fixed``). Per leg ``<side>_thigh``, ``<side>_shank``, ``<side>_foot`` with
  hinges ``<side>_hip``, ``<side>_knee``, ``<side>_ankle`` about -y (the paper's signs).
- One motor DOF per actuated structure, ``<side>_<joint>_motor``: a hinge on a massless-ish rotor
  body fixed to the trunk, with the reflected inertia n_g^2 (I_r + I_g) as its inertia and
  n_g^2 d_vg as joint damping. The trunk never rotates, so each motor DOF is exactly the 1-D motor
  dynamics of docs/architecture.md ("The plant model") (motor masses are lumped into the segments they sit on).
- Gearhead play (``unmodelled.gearbox_backlash_deg`` > 0): each motor drives an output body
  ``<side>_<joint>_output`` (its own small inertia) across a dead band, the fixed tendon
  ``<side>_<joint>_play`` = theta_motor - theta_output limited to +-play/2 (MuJoCo's limit
  constraint: the flanks); the SEAs attach to the output. Without play they attach to the motor.
- Hip b-SEA ``<side>_gl_ilio``: a fixed tendon theta_H - q_H with stiffness k_e (exact, native).
- Cables, u-SEAs VAS, SOL and passive PL, TA (and RF, BF, GAS when enabled): spatial tendons guide
  -> fixation of stiffness 0 that give MuJoCo's length and moment arms; the plant adds the cable
  force k_e max(||l|| - L0 + r_M theta, 0) (theta = 0 for a passive one), damped while taut, on the
  joints and a u-SEA's motor each step (:class:`biobiped_sim.kernel.Cables`): MuJoCo has no tendon
  that mixes a spatial path with a joint term, and its tendon damping would act while slack too.
- Drives: per motor ``<motor>_drive`` (gain n_g k_t / R_a on the commanded voltage; the impedance
  gains go into its bias so that MuJoCo integrates -kd theta_dot implicitly; forcerange = the
  supply saturation) and ``<motor>_emf`` (the back-EMF torque -(n_g k_t / R_a) k_v n_g theta_dot),
  both times :func:`drive_share` (1 without inductance; the plant adds the rest, kernel.Drives).
- Contact points ``<side>_heel``, ``<side>_toe`` (sites with linear velocity sensors) for the
  paper's contact law; sphere geoms there collide with the floor only with ``contact.model: mujoco``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

from biobiped_model.config import SIDES, PlantConfig
from biobiped_model.geometry import LegGeometry, cable_paths
from biobiped_model.laws import current_weights

#: Rotor bodies are tiny point masses; their inertia about the motor axis is the reflected inertia.
ROTOR_MASS = 1e-3
CONTACT_RADIUS = 0.01


def _v(*xs: float) -> str:
    return " ".join(repr(float(x)) for x in xs)


def _xz(p: Sequence[float], y: float = 0.0) -> str:
    return _v(p[0], y, p[1])


def winding(config: PlantConfig) -> tuple[float, float, float]:
    """The robot's armature current over one physics step: (e, g, g2) of
    :func:`biobiped_model.laws.current_weights` (all 0 without inductance)."""
    return current_weights(config.drive.inductance, config.motor.armature_resistance, config.simulation.physics_step)


def drive_share(config: PlantConfig) -> float:
    """The part of a physics step's mean armature current that follows the step's own voltage
    (1 - g of :func:`winding`; 1 without inductance)."""
    return 1.0 - winding(config)[1]


def build_xml(config: PlantConfig, keyframes: Mapping[str, Sequence[float]] | None = None) -> str:
    """The MJCF text of the robot and its scene.

    Args:
        config: Plant configuration.
        keyframes: Named full qpos vectors (the order of the compiled model) to add as ``<key>``.
    """
    robot, motor, sim, unmodelled = config.robot, config.motor, config.simulation, config.unmodelled

    def friction(torque: float) -> str:
        """Coulomb friction of a dof: a MuJoCo friction-loss constraint, made as stiff as the step
        allows (time constant 4 physics steps, MuJoCo's default 0.02 s lets a held dof creep)."""
        return f' frictionloss="{torque!r}" solreffriction="{4 * sim.physics_step!r} 1"'

    leg = LegGeometry.from_config(config)
    paths = cable_paths(config)
    native_contact = config.contact.model == "mujoco"
    contype = 1 if native_contact else 0
    # the actuators carry the part of each step's current that follows its voltage (kernel.Drives)
    g_per_volt = motor.torque_per_volt * drive_share(config)
    emf = g_per_volt * motor.speed_constant * motor.gear_ratio
    saturation = g_per_volt * motor.supply_voltage
    rotor_inertia = motor.reflected_inertia
    play, output_inertia = math.radians(unmodelled.gearbox_backlash_deg), unmodelled.gearbox_output_inertia
    output = "output" if play > 0.0 else "motor"     # the joint the SEAs attach to
    substeps = sim.substeps

    out: list[str] = []
    w = out.append
    w('<mujoco model="biobiped1">')
    w('  <compiler angle="radian" autolimits="true"/>')
    w(f'  <!-- physics step {sim.physics_step} s: {substeps} steps per control period of '
      f'{sim.control_period} s -->')
    w(f'  <option timestep="{sim.physics_step!r}" integrator="{sim.integrator}" '
      f'gravity="0 0 {-sim.gravity!r}"/>')
    w('  <visual><global offwidth="1280" offheight="720"/></visual>')
    # what the pictures show (no physics): a lit sky gradient and a checkered floor (0.25 m squares),
    # so that height and depth read, as in MuJoCo's and dm_control's scenes
    w('  <asset>')
    w('    <texture name="sky" type="skybox" builtin="gradient" rgb1="0.62 0.76 0.92" rgb2="0.16 0.2 0.28" '
      'width="256" height="256"/>')
    w('    <texture name="checker" type="2d" builtin="checker" rgb1="0.8 0.8 0.76" rgb2="0.6 0.6 0.56" '
      'mark="edge" markrgb="0.42 0.42 0.4" width="256" height="256"/>')
    w('    <material name="floor" texture="checker" texrepeat="12 12" reflectance="0"/>')
    w('  </asset>')
    w('  <default>')
    w('    <default class="leg">')
    w(f'      <joint type="hinge" axis="0 -1 0" damping="{unmodelled.joint_damping!r}" armature="0"/>')
    w('      <geom type="capsule" size="0.02" contype="0" conaffinity="0" rgba="0.6 0.6 0.65 1"/>')
    w('    </default>')
    w('    <default class="rotor">')
    w(f'      <joint type="hinge" axis="0 -1 0" damping="{motor.reflected_damping!r}" armature="0"'
      f'{friction(unmodelled.gearbox_friction)}/>')
    w('      <geom type="cylinder" size="0.015 0.01" euler="1.5707963 0 0" contype="0" conaffinity="0" '
      'rgba="0.2 0.2 0.2 1" mass="0"/>')
    w('    </default>')
    w(f'    <default class="contact"><geom type="sphere" size="{CONTACT_RADIUS}" contype="{contype}" '
      f'conaffinity="{contype}" condim="3" friction="{config.contact.mu_kinetic!r} 0.005 0.0001" '
      f'rgba="0.8 0.3 0.3 1" mass="0"/></default>')
    w('    <default class="cable"><site type="sphere" size="0.006" rgba="0.9 0.7 0.1 1"/></default>')
    w('  </default>')
    w('  <worldbody>')
    w('    <light name="sun" pos="0 -2 3" dir="0 0.5 -1" directional="true"/>')
    w(f'    <geom name="floor" type="plane" size="3 3 0.1" contype="{contype}" conaffinity="{contype}" '
      f'material="floor"/>')
    base_pos = "0 0 0" if sim.base == "slide" else _v(0, 0, sim.base_height)
    w(f'    <body name="trunk" pos="{base_pos}">')
    if sim.base == "slide":
        w('      <joint name="base_z" type="slide" axis="0 0 1" damping="0"/>')
    trunk = robot.trunk
    ti = trunk.mass * (0.25**2 + 0.15**2) / 12.0
    w(f'      <inertial pos="0 0 {trunk.com_height!r}" mass="{trunk.mass!r}" diaginertia="{_v(ti, ti, ti)}"/>')
    w(f'      <geom name="trunk" type="box" pos="0 0 {trunk.com_height!r}" size="0.06 {trunk.hip_width / 2 + 0.03!r} 0.12" '
      f'contype="0" conaffinity="0" mass="0" rgba="0.3 0.45 0.7 1"/>')
    w('      <site name="base" pos="0 0 0" size="0.01"/>')
    for side in SIDES:
        y = trunk.hip_width / 2 * (1 if side == "left" else -1)
        for name, path in paths.items():
            if path.guide_segment == 0:
                w(f'      <site name="{side}_{name}_guide" class="cable" pos="{_xz(path.guide, y)}"/>')
        for k, joint in enumerate(("hip", "knee", "ankle")):
            pos = _v(-0.04 + 0.04 * k, y * 0.6, 0.12)
            w(f'      <body name="{side}_{joint}_rotor" pos="{pos}">')
            if joint == "hip" and (unmodelled.hip_friction > 0.0 or unmodelled.hip_damping > 0.0):
                # the hip transmission's friction, on top of the gearbox's
                w(f'        <joint name="{side}_{joint}_motor" class="rotor" '
                  f'damping="{motor.reflected_damping + unmodelled.hip_damping!r}"'
                  f'{friction(unmodelled.gearbox_friction + unmodelled.hip_friction)}/>')
            else:
                w(f'        <joint name="{side}_{joint}_motor" class="rotor"/>')
            w(f'        <inertial pos="0 0 0" mass="{ROTOR_MASS!r}" diaginertia="{_v(rotor_inertia, rotor_inertia, rotor_inertia)}"/>')
            w(f'        <geom name="{side}_{joint}_rotor" class="rotor"/>')
            w('      </body>')
            if play > 0.0:          # the gearhead's output, across its play from the rotor
                w(f'      <body name="{side}_{joint}_output" pos="{pos}">')
                w(f'        <joint name="{side}_{joint}_output" type="hinge" axis="0 -1 0" damping="0" armature="0"/>')
                w(f'        <inertial pos="0 0 0" mass="{ROTOR_MASS!r}" diaginertia="{_v(*[output_inertia] * 3)}"/>')
                w('      </body>')
    for side in SIDES:
        y = trunk.hip_width / 2 * (1 if side == "left" else -1)
        _leg_xml(w, config, leg, paths, side, y)
    w('    </body>')
    w('  </worldbody>')

    def damping(value: float) -> str:
        return f' damping="{value!r}"' if value > 0.0 else ""

    w('  <tendon>')
    for side in SIDES:
        w(f'    <fixed name="{side}_gl_ilio" stiffness="{config.structures.gl_ilio.stiffness!r}" springlength="0"'
          f'{damping(unmodelled.bsea_damping)}>')
        w(f'      <joint joint="{side}_hip_{output}" coef="1"/>')
        w(f'      <joint joint="{side}_hip" coef="-1"/>')
        w('    </fixed>')
        if play > 0.0:
            for joint in ("hip", "knee", "ankle"):
                # the play: theta_motor - theta_output within +-play/2, its flanks a stiff limit
                w(f'    <fixed name="{side}_{joint}_play" limited="true" range="{_v(-play / 2, play / 2)}" '
                  f'solreflimit="{2 * sim.physics_step!r} 1" solimplimit="0.99 0.999 0.001">')
                w(f'      <joint joint="{side}_{joint}_motor" coef="1"/>')
                w(f'      <joint joint="{side}_{joint}_output" coef="-1"/>')
                w('    </fixed>')
        for name in paths:          # force, damping (while taut) and guide friction from the plant's compiled step
            w(f'    <spatial name="{side}_{name}" stiffness="0" width="0.003" rgba="0.9 0.6 0.1 1">')
            w(f'      <site site="{side}_{name}_guide"/>')
            w(f'      <site site="{side}_{name}_fixation"/>')
            w('    </spatial>')
    w('  </tendon>')

    w('  <actuator>')
    for side in SIDES:
        for joint in ("hip", "knee", "ankle"):
            m = f"{side}_{joint}_motor"
            w(f'    <general name="{m}_drive" joint="{m}" gainprm="{g_per_volt!r}" biastype="affine" '
              f'biasprm="0 0 0" forcelimited="true" forcerange="{_v(-saturation, saturation)}"/>')
            w(f'    <general name="{m}_emf" joint="{m}" gainprm="0" biastype="affine" biasprm="0 0 {-emf!r}"/>')
    w('  </actuator>')

    w('  <sensor>')
    for side in SIDES:
        for point in ("heel", "toe"):
            w(f'    <framelinvel name="{side}_{point}_velocity" objtype="site" objname="{side}_{point}"/>')
    w('  </sensor>')

    if keyframes:
        w('  <keyframe>')
        for name, qpos in keyframes.items():
            w(f'    <key name="{name}" qpos="{_v(*qpos)}"/>')
        w('  </keyframe>')
    w('</mujoco>')
    return "\n".join(out) + "\n"


def _leg_xml(w, config: PlantConfig, leg: LegGeometry, paths, side: str, y: float) -> None:
    robot = config.robot
    indent = "    "

    def sites(segment: int, depth: str) -> None:
        for name, path in paths.items():
            if path.guide_segment == segment:
                w(f'{depth}<site name="{side}_{name}_guide" class="cable" pos="{_xz(path.guide)}"/>')
            if path.fixation_segment == segment:
                w(f'{depth}<site name="{side}_{name}_fixation" class="cable" pos="{_xz(path.fixation)}"/>')

    def rod_inertial(depth: str, mass: float, length: float, com_fraction: float) -> None:
        i = mass * length**2 / 12.0
        w(f'{depth}<inertial pos="0 0 {-com_fraction * length!r}" mass="{mass!r}" '
          f'diaginertia="{_v(i, i, i * 1e-2 + 1e-6)}"/>')

    d = indent * 3
    w(f'{d}<body name="{side}_thigh" pos="{_v(0, y, 0)}">')
    w(f'{d}  <joint name="{side}_hip" class="leg"/>')
    rod_inertial(d + "  ", robot.thigh.mass, robot.thigh.length, robot.thigh.com_fraction)
    w(f'{d}  <geom name="{side}_thigh" class="leg" fromto="0 0 0 0 0 {-robot.thigh.length!r}" mass="0"/>')
    sites(1, d + "  ")
    d2 = d + "  "
    w(f'{d2}<body name="{side}_shank" pos="0 0 {-robot.thigh.length!r}">')
    w(f'{d2}  <joint name="{side}_knee" class="leg"/>')
    rod_inertial(d2 + "  ", robot.shank.mass, robot.shank.length, robot.shank.com_fraction)
    w(f'{d2}  <geom name="{side}_shank" class="leg" fromto="0 0 0 0 0 {-robot.shank.length!r}" size="0.018" mass="0"/>')
    sites(2, d2 + "  ")
    d3 = d2 + "  "
    foot = robot.foot
    heel, toe = leg.heel, leg.toe
    mid = ((heel[0] + toe[0]) / 2, (heel[1] + toe[1]) / 2)
    fi = foot.mass * foot.length**2 / 12.0
    w(f'{d3}<body name="{side}_foot" pos="0 0 {-robot.shank.length!r}">')
    w(f'{d3}  <joint name="{side}_ankle" class="leg"/>')
    w(f'{d3}  <inertial pos="{_xz(mid)}" mass="{foot.mass!r}" diaginertia="{_v(fi * 0.1, fi, fi)}"/>')
    w(f'{d3}  <geom name="{side}_foot" class="leg" fromto="{_xz(heel)} {_xz(toe)}" size="0.012" mass="0"/>')
    w(f'{d3}  <geom name="{side}_ankle_strut" class="leg" fromto="0 0 0 {_xz(mid)}" size="0.01" mass="0"/>')
    for point, pos in (("heel", heel), ("toe", toe)):
        # The sphere's bottom is the contact point when the sole is flat: its centre sits one
        # radius above it, along the sole's normal.
        beta = foot.sole_pitch_at_zero
        centre = (pos[0] - CONTACT_RADIUS * math.sin(beta), pos[1] + CONTACT_RADIUS * math.cos(beta))
        w(f'{d3}  <site name="{side}_{point}" pos="{_xz(pos)}" size="0.008" rgba="1 0.2 0.2 1"/>')
        w(f'{d3}  <geom name="{side}_{point}" class="contact" pos="{_xz(centre)}"/>')
    sites(3, d3 + "  ")
    w(f'{d3}</body>')
    w(f'{d2}</body>')
    w(f'{d}</body>')


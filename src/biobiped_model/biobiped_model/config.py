"""The plant's typed configuration: BioBiped1's bodies, motors, elastic structures and contact.

Values come from ``config/biobiped1.yaml`` (section ``/**``, shared by every node); the defaults
here are the same numbers, so that a test can build a plant without a file. Units are SI, angles in
radians inside; keys ending ``_deg`` are degrees and are converted by the properties below.
"""

from __future__ import annotations

import dataclasses
import math
import pathlib
from collections.abc import Iterable, Sequence

import numpy as np

from biobiped_model import params
from biobiped_model.params import param

SIDES = ("left", "right")
JOINT_TYPES = ("hip", "knee", "ankle")
CONTACT_POINTS = ("heel", "toe")
MONO_STRUCTURES = ("vas", "pl", "sol", "ta")
BI_STRUCTURES = ("rf", "bf", "gas")
#: Every elastic structure of a leg: the b-SEA, the u-SEAs, the passive mono- and biarticular springs.
STRUCTURES = ("gl_ilio", "vas", "pl", "sol", "ta", "rf", "bf", "gas")
#: The actuated structure of each joint (paper eqs. 1-3: exactly one per joint).
ACTUATED = {"hip": "gl_ilio", "knee": "vas", "ankle": "sol"}


def joint_names() -> tuple[str, ...]:
    """``left_hip, left_knee, left_ankle, right_hip, ...`` (the order of every joint array)."""
    return tuple(f"{s}_{j}" for s in SIDES for j in JOINT_TYPES)


def motor_names() -> tuple[str, ...]:
    """``left_hip_motor, ...`` in the order of :func:`joint_names`."""
    return tuple(f"{n}_motor" for n in joint_names())


@dataclasses.dataclass(frozen=True)
class Segment:
    mass: float = param(unit="kg", low=0.01, high=50.0, doc="segment mass, motors included")
    length: float = param(unit="m", low=0.05, high=1.0, doc="joint-to-joint length")
    com_fraction: float = param(0.45, low=0.0, high=1.0,
                                doc="centre of mass from the proximal joint, fraction of length")


@dataclasses.dataclass(frozen=True)
class Foot:
    mass: float = param(0.2143, unit="kg", low=0.01, high=10.0)
    length: float = param(0.1482, unit="m", low=0.05, high=0.5, doc="heel to toe")
    ankle_height: float = param(0.06, unit="m", low=0.0, high=0.3, doc="ankle above the sole")
    heel_distance: float = param(0.0482, unit="m", low=0.0, high=0.3,
                                 doc="heel behind the ankle, along the sole")
    sole_pitch_at_zero_deg: float = param(12.51, unit="deg", low=-60.0, high=60.0,
                                          doc="toe-up pitch of the sole at q = 0")

    @property
    def sole_pitch_at_zero(self) -> float:
        return math.radians(self.sole_pitch_at_zero_deg)


@dataclasses.dataclass(frozen=True)
class Trunk:
    mass: float = param(6.0, unit="kg", low=0.1, high=100.0)
    com_height: float = param(0.15, unit="m", low=-0.5, high=1.0, doc="centre of mass above the hips")
    hip_width: float = param(0.18, unit="m", low=0.05, high=0.6, doc="lateral hip-to-hip distance")


@dataclasses.dataclass(frozen=True)
class Robot:
    trunk: Trunk = param(Trunk())
    thigh: Segment = param(Segment(mass=1.5714, length=0.32))
    shank: Segment = param(Segment(mass=0.2143, length=0.32))
    foot: Foot = param(Foot())


@dataclasses.dataclass(frozen=True)
class Motor:
    """Geared DC motor, the same in hip, knee and ankle (paper Table 1)."""

    torque_constant: float = param(2.6e-2, unit="N m/A", low=1e-4, high=10.0, doc="k_t")
    speed_constant: float = param(2.6e-2, unit="V s/rad", low=1e-4, high=10.0, doc="k_v (rotor side)")
    armature_resistance: float = param(0.611, unit="Ohm", low=1e-3, high=100.0, doc="R_a")
    rotor_inertia: float = param(3.3e-6, unit="kg m^2", low=1e-9, high=1.0, doc="I_r")
    gear_ratio: float = param(66.0, low=1.0, high=1000.0, doc="n_g")
    gearbox_inertia: float = param(7e-8, unit="kg m^2", low=0.0, high=1.0, doc="I_g (rotor side)")
    viscous_damping: float = param(1.5e-4, unit="N m s/rad", low=0.0, high=1.0,
                                   doc="d_vg, rotor and gearbox, rotor side")
    supply_voltage: float = param(24.0, unit="V", low=1.0, high=200.0, doc="drive saturates |u| here")
    spool_radius: float = param(0.015, unit="m", low=1e-3, high=0.1,
                                doc="r_M, gearhead output radius the u-SEA cable winds on")

    @property
    def reflected_inertia(self) -> float:
        """Output-side motor inertia n_g^2 (I_r + I_g) [kg m^2]."""
        return self.gear_ratio**2 * (self.rotor_inertia + self.gearbox_inertia)

    @property
    def reflected_damping(self) -> float:
        """Output-side viscous damping n_g^2 d_vg [N m s/rad]."""
        return self.gear_ratio**2 * self.viscous_damping

    @property
    def torque_per_volt(self) -> float:
        """Output torque per volt at standstill, n_g k_t / R_a [N m/V]."""
        return self.gear_ratio * self.torque_constant / self.armature_resistance


@dataclasses.dataclass(frozen=True)
class TorsionalSEA:
    """Bidirectional SEA (hip GL-ILIO): tau = k_e (theta - q)."""

    stiffness: float = param(185.1, unit="N m/rad", low=1.0, high=1e4, doc="k_e")


@dataclasses.dataclass(frozen=True)
class MonoStructure:
    """A tension-only cable spring across one joint (u-SEA VAS/SOL or passive PL/TA).

    The cable runs from a guide point on the proximal segment to a fixation point on the distal
    segment at the lever distance of its attachment number, in direction ``lever_angle_deg`` of the
    distal joint frame (x forward, z up, at q = 0 aligned with the proximal frame).
    """

    stiffness: float = param(unit="N/m", low=1.0, high=1e7, doc="k_e of the linear spring")
    attachment: int = param(unit="", low=1, high=4, doc="attachment number (Table 1)")
    rest_angle_deg: float = param(unit="deg", low=-180.0, high=180.0,
                                  doc="joint angle at which the cable becomes taut (theta = 0)")
    guide_point: tuple[float, ...] = param(unit="m", low=-0.5, high=0.5, length=2,
                                           doc="[x, z] on the proximal segment, from the joint")
    lever_angle_deg: float = param(unit="deg", low=-360.0, high=360.0,
                                   doc="direction of the fixation lever in the distal frame")
    enabled: bool = param(True, doc="u-SEAs must stay enabled; passive ones may be detached")

    @property
    def rest_angle(self) -> float:
        return math.radians(self.rest_angle_deg)

    @property
    def lever_angle(self) -> float:
        return math.radians(self.lever_angle_deg)


@dataclasses.dataclass(frozen=True)
class BiStructure:
    """A passive tension-only spring spanning two joints (RF, BF: hip-knee; GAS: knee-ankle)."""

    stiffness: float = param(unit="N/m", low=1.0, high=1e7)
    attachment: int = param(unit="", low=1, high=4, doc="attachment number on the distal segment")
    rest_angles_deg: tuple[float, ...] = param(unit="deg", low=-180.0, high=180.0, length=2,
                                               doc="[proximal joint, distal joint] angles where it is taut")
    guide_point: tuple[float, ...] = param(unit="m", low=-0.5, high=0.5, length=2,
                                           doc="[x, z] on the segment above the proximal joint")
    lever_angle_deg: float = param(unit="deg", low=-360.0, high=360.0)
    enabled: bool = param(False, doc="attached (the paper's study ran without them)")

    @property
    def rest_angles(self) -> tuple[float, float]:
        return (math.radians(self.rest_angles_deg[0]), math.radians(self.rest_angles_deg[1]))

    @property
    def lever_angle(self) -> float:
        return math.radians(self.lever_angle_deg)


@dataclasses.dataclass(frozen=True)
class Structures:
    gl_ilio: TorsionalSEA = param(TorsionalSEA())
    vas: MonoStructure = param(MonoStructure(stiffness=15.5e3, attachment=4, rest_angle_deg=-70.0,
                                             guide_point=(0.0532, 0.15), lever_angle_deg=26.68))
    pl: MonoStructure = param(MonoStructure(stiffness=6.7e3, attachment=1, rest_angle_deg=-70.0,
                                            guide_point=(-0.04, 0.15), lever_angle_deg=225.0))
    sol: MonoStructure = param(MonoStructure(stiffness=13.3e3, attachment=4, rest_angle_deg=15.0,
                                             guide_point=(-0.04, 0.15), lever_angle_deg=180.0))
    ta: MonoStructure = param(MonoStructure(stiffness=4.1e3, attachment=1, rest_angle_deg=15.0,
                                            guide_point=(0.04, 0.15), lever_angle_deg=0.0))
    rf: BiStructure = param(BiStructure(stiffness=6.7e3, attachment=4, rest_angles_deg=(13.0, -26.0),
                                        guide_point=(0.05, 0.05), lever_angle_deg=45.0))
    bf: BiStructure = param(BiStructure(stiffness=6.7e3, attachment=2, rest_angles_deg=(13.0, -26.0),
                                        guide_point=(-0.05, 0.0), lever_angle_deg=225.0))
    gas: BiStructure = param(BiStructure(stiffness=10e3, attachment=3, rest_angles_deg=(-26.0, 13.0),
                                         guide_point=(-0.03, 0.05), lever_angle_deg=180.0))
    attachment_levers: tuple[float, ...] = param(
        (0.025, 0.0375, 0.05, 0.0625), unit="m", low=0.001, high=0.2, length=4,
        doc="lever distance of attachment numbers 1..4")

    def lever(self, attachment: int) -> float:
        """Lever distance [m] of an attachment number."""
        return self.attachment_levers[attachment - 1]


@dataclasses.dataclass(frozen=True)
class Contact:
    """Ground contact (paper Table 1, its Ref. 14), per contact point (heel, toe of each foot)."""

    model: str = param("paper", choices=("paper", "mujoco"),
                       doc="'paper': the law below, computed per point; 'mujoco': MuJoCo's own")
    stiffness: float = param(8e3, unit="N/m", low=1.0, high=1e8, doc="k_c")
    damping: float = param(1e4, unit="N s/m^2", low=0.0, high=1e8, doc="lambda_c: F_n = k_c d + lambda_c d d_dot")
    mu_kinetic: float = param(0.6, low=0.0, high=5.0, doc="mu_fk, sliding friction coefficient")
    stiction_velocity: float = param(1e-3, unit="m/s", low=1e-6, high=1.0, doc="v_stic: slip to stick below")
    mu_static: float = param(0.8, low=0.0, high=5.0, doc="mu_fs, maximum stiction coefficient")
    tangential_stiffness: float = param(1e4, unit="N/m", low=0.0, high=1e8, doc="k_fs")
    tangential_damping: float = param(40.0, unit="N s/m", low=0.0, high=1e6, doc="d_fs")


@dataclasses.dataclass(frozen=True)
class Unmodelled:
    """The robot's physics that the planner's inverse neglects, as the paper's does ("we neglect
    damping terms in the computation of the inverse models. However, damping is incorporated in the
    dynamics equations of the motor, transmission and joint for the forward dynamics simulation";
    "the computation of the hip transmission torque does not consider any friction"). Only the
    simulated robot applies these; the bases of the values are in config/biobiped1.yaml."""

    joint_damping: float = param(0.02, unit="N m s/rad", low=0.0, high=10.0,
                                 doc="viscous damping in every leg joint (bearings)")
    cable_damping: float = param(5.0, unit="N s/m", low=0.0, high=1e4,
                                 doc="viscous damping along every cable spring (u-SEAs and passive), while taut")
    cable_guide_friction: float = param(0.12, low=0.0, high=1.0,
                                        doc="mu of a u-SEA cable over its guide (the capstan equation)")
    cable_wrap_deg: float = param(75.0, unit="deg", low=0.0, high=360.0,
                                  doc="the angle a u-SEA cable wraps its guide by")
    cable_slide_velocity: float = param(0.02, unit="m/s", low=1e-4, high=1.0,
                                        doc="v_s of the guide friction: the sliding speed over which it changes direction")
    bsea_damping: float = param(0.2, unit="N m s/rad", low=0.0, high=100.0,
                                doc="viscous damping across the hip b-SEA's spring")
    gearbox_friction: float = param(0.2, unit="N m", low=0.0, high=100.0,
                                    doc="Coulomb friction of every motor's gearbox, output side, at no load")
    gearbox_backlash_deg: float = param(1.0, unit="deg", low=0.0, high=10.0,
                                        doc="the gearhead's play at the output: a dead band between the motor's "
                                            "and the output's angle (0: none)")
    gearbox_output_inertia: float = param(5e-5, unit="kg m^2", low=1e-7, high=1.0,
                                          doc="what turns on the output side of the play (last stage, shaft, spool)")
    gearbox_efficiency: float = param(0.7, low=0.05, high=1.0,
                                      doc="the gearhead's efficiency under load: a Coulomb friction of (1 - efficiency) "
                                          "|tau_m| on top of the no-load friction (1: none)")
    hip_friction: float = param(0.1, unit="N m", low=0.0, high=100.0,
                                doc="Coulomb friction of the hip transmission, on top of its gearbox's")
    hip_damping: float = param(0.05, unit="N m s/rad", low=0.0, high=100.0,
                               doc="viscous friction of the hip transmission, output side")


@dataclasses.dataclass(frozen=True)
class Identified:
    """The losses the planner's model knows, identified from the robot's measured signals
    (``biobiped identify``; biobiped_planning.identification): Step 2's inverse includes them (the
    guide friction by the capstan equation, the gearheads' play as the offset the rotor keeps from
    the output), with the laws the simulated robot applies (:mod:`biobiped_model.laws`). All
    zero, the default, is the paper's inverse, which neglects them. The simulated robot ignores this
    section: its own physics is ``unmodelled``."""

    cable_wrap_friction: float = param(0.0, unit="rad", low=0.0, high=5.0,
                                       doc="mu phi of a u-SEA cable's guide (friction coefficient times wrap angle)")
    cable_slide_velocity: float = param(0.02, unit="m/s", low=1e-4, high=1.0,
                                        doc="v_s over which the guide friction changes direction (numerical, as the robot's)")
    gearbox_backlash_deg: float = param(0.0, unit="deg", low=0.0, high=10.0,
                                        doc="the gearheads' play: the rotor leads the loaded output by half of it")
    bsea_damping: float = param(0.0, unit="N m s/rad", low=0.0, high=100.0,
                                doc="viscous damping across the hip b-SEA's spring (in its inverse: the "
                                    "deflection from k x + c x' = tau)")
    gearbox_friction: float = param(0.0, unit="N m", low=0.0, high=100.0,
                                    doc="the gearheads' Coulomb friction at no load, output side (every motor)")
    hip_friction: float = param(0.0, unit="N m", low=0.0, high=100.0,
                                doc="the hip transmission's Coulomb friction, on top of its gearhead's")
    gearbox_load_friction: float = param(0.0, low=0.0, high=0.95,
                                         doc="the gearheads' Coulomb friction per N m of motor torque, 1 - efficiency")
    hip_damping: float = param(0.0, unit="N m s/rad", low=0.0, high=100.0,
                               doc="the hip transmission's viscous friction, output side")
    gearbox_slide_velocity: float = param(0.05, unit="rad/s", low=1e-4, high=10.0,
                                          doc="output speed over which the feedforward's friction goes from holding "
                                              "(at rest) to sliding (numerical)")

    def gearhead(self, motor_joints) -> tuple[np.ndarray, np.ndarray]:
        """Per motor (``motor_joints``: hip, knee or ankle of each): the no-load Coulomb friction [N m]
        and the viscous friction [N m s/rad] beyond the motor's own."""
        hip = np.array([j == "hip" for j in motor_joints])
        return (self.gearbox_friction + np.where(hip, self.hip_friction, 0.0), np.where(hip, self.hip_damping, 0.0))


@dataclasses.dataclass(frozen=True)
class Drive:
    """The motor drive's own current loop (it clamps |i| at the physics rate; the supply clamps u)
    and the winding's inductance, which the planner's quasi-static electrics neglect."""

    limit_current: bool = param(True, doc="enforce current_limit inside the drive")
    current_limit: float = param(15.0, unit="A", low=0.1, high=1e4, doc="|i| the current loop allows")
    inductance: float = param(1.2e-4, unit="H", low=0.0, high=1e-2,
                              doc="armature inductance L (0: the current follows the voltage at once)")


@dataclasses.dataclass(frozen=True)
class Sensors:
    """What the robot's encoders deliver (section ``sensors``; all zero: exact). The simulated
    robot's published joint and motor states go through these; the exact state goes on the
    ground-truth topics."""

    joint_counts: int = param(0, low=0, high=2**31 - 1,
                              doc="joint encoder counts per revolution (0: not quantized)")
    motor_counts: int = param(0, low=0, high=2**31 - 1,
                              doc="motor encoder counts per revolution of the gearbox output (0: not quantized)")
    joint_noise_deg: float = param(0.0, unit="deg", low=0.0, high=10.0, doc="white noise on measured joint angles (std)")
    motor_noise_deg: float = param(0.0, unit="deg", low=0.0, high=10.0, doc="white noise on measured motor angles (std)")
    latency: float = param(0.0, unit="s", low=0.0, high=1.0,
                           doc="measurement age when published: a whole number of control periods")
    seed: int = param(0, low=0, high=2**31 - 1, doc="of the noise")

    @property
    def ideal(self) -> bool:
        """Exact sensors: every setting at its default (none), whatever the noise seed."""
        return dataclasses.replace(self, seed=0) == Sensors()


#: The sensors of ``biobiped hop --sensors robot`` (the bases are estimates, as in the config file):
#: joints: a 14-bit absolute magnetic encoder (16384 counts/rev) with 0.01 deg of noise (half its
#: step); motors: a 500-line incremental encoder on the rotor read in quadrature (2000 counts per
#: rotor revolution, times the 66:1 gearbox: 132000 per output revolution), noise-free; one control
#: period of latency (the bus cycle that delivers the measurement).
ROBOT_SENSORS = {"sensors.joint_counts": 16384, "sensors.motor_counts": 132000, "sensors.joint_noise_deg": 0.01,
                 "sensors.motor_noise_deg": 0.0, "sensors.latency": 1e-3}
#: ``--ideal``: the robot is the model (no unmodelled physics, no current limit, exact sensors):
#: every loss of Unmodelled at zero (the gearhead's efficiency 1; the guide friction's v_s and the
#: output's inertia, which act only with friction or play, kept), no inductance, every field of
#: Sensors at its default.
IDEAL_ROBOT = {**{f"unmodelled.{f.name}": 0.0 for f in dataclasses.fields(Unmodelled)
                  if f.name not in ("gearbox_efficiency", "cable_slide_velocity", "gearbox_output_inertia")},
               "unmodelled.gearbox_efficiency": 1.0,
               "drive.limit_current": False,
               "drive.inductance": 0.0,
               **{f"sensors.{f.name}": getattr(Sensors(), f.name) for f in dataclasses.fields(Sensors) if f.name != "seed"}}
#: Groups only the simulated robot has: giving one to the model (planner, controller) is an error.
ROBOT_ONLY = ("unmodelled", "drive", "sensors")


@dataclasses.dataclass(frozen=True)
class JointGains:
    kp: float = param(unit="V/rad", low=0.0, high=1e5)
    kd: float = param(unit="V s/rad", low=0.0, high=1e4)


@dataclasses.dataclass(frozen=True)
class Gains:
    """Motor PD gains (paper Table 1), volts per radian of output-side motor angle."""

    hip: JointGains = param(JointGains(kp=200.0, kd=50.0))
    knee: JointGains = param(JointGains(kp=30.0, kd=8.0))
    ankle: JointGains = param(JointGains(kp=30.0, kd=4.0))

    def of(self, joint_type: str) -> JointGains:
        return getattr(self, joint_type)

    def per_motor(self, names: Sequence[str] | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(kp [V/rad], kd [V s/rad]) per motor of ``names`` (default :func:`motor_names`), by its joint type."""
        types = [name.split("_")[1] for name in (motor_names() if names is None else names)]
        return np.array([self.of(t).kp for t in types]), np.array([self.of(t).kd for t in types])


@dataclasses.dataclass(frozen=True)
class Simulation:
    physics_step: float = param(1.25e-4, unit="s", low=1e-6, high=1e-2)
    control_period: float = param(1e-3, unit="s", low=1e-5, high=0.1,
                                  doc="must be an integer multiple of physics_step")
    integrator: str = param("implicitfast", choices=("implicitfast", "implicit", "Euler"))
    gravity: float = param(9.81, unit="m/s^2", low=0.0, high=30.0)
    base: str = param("slide", choices=("slide", "fixed"),
                      doc="'slide': trunk on the rig's vertical guide; 'fixed': hung in the air")
    base_height: float = param(1.0, unit="m", low=0.1, high=5.0, doc="hip height when base is fixed")

    @property
    def substeps(self) -> int:
        """Physics steps per control period (checked to be a whole number)."""
        ratio = self.control_period / self.physics_step
        n = round(ratio)
        if n < 1 or abs(ratio - n) > 1e-9 * max(1.0, ratio):
            raise params.ConfigError(
                f"simulation.control_period ({self.control_period} s) must be an integer multiple of "
                f"simulation.physics_step ({self.physics_step} s); the ratio is {ratio:.6g}")
        return n


@dataclasses.dataclass(frozen=True)
class Posture:
    """A leg posture (hip, knee, ankle) in degrees, the same for both legs."""

    hip_deg: float = param(unit="deg", low=-120.0, high=120.0)
    knee_deg: float = param(unit="deg", low=-160.0, high=0.0)
    ankle_deg: float = param(unit="deg", low=-90.0, high=90.0)

    @property
    def radians(self) -> tuple[float, float, float]:
        return tuple(math.radians(a) for a in (self.hip_deg, self.knee_deg, self.ankle_deg))


@dataclasses.dataclass(frozen=True)
class Postures:
    q_flex: Posture = param(Posture(hip_deg=26.0, knee_deg=-63.0, ankle_deg=13.0))
    q_ex: Posture = param(Posture(hip_deg=13.0, knee_deg=-26.0, ankle_deg=-13.0))


@dataclasses.dataclass(frozen=True)
class PlantConfig:
    """Everything the plant is built from (section ``/**`` of ``config/biobiped1.yaml``)."""

    robot: Robot = param(Robot())
    motor: Motor = param(Motor())
    structures: Structures = param(Structures())
    contact: Contact = param(Contact())
    gains: Gains = param(Gains())
    simulation: Simulation = param(Simulation())
    postures: Postures = param(Postures())
    unmodelled: Unmodelled = param(Unmodelled())
    identified: Identified = param(Identified())
    drive: Drive = param(Drive())
    sensors: Sensors = param(Sensors())

    def __post_init__(self) -> None:
        self.simulation.substeps  # noqa: B018  (validates the step ratio at construction)
        self.latency_periods  # noqa: B018  (validates the latency)

    @property
    def latency_periods(self) -> int:
        """``sensors.latency`` in control periods (checked to be a whole number)."""
        ratio = self.sensors.latency / self.simulation.control_period
        n = round(ratio)
        if abs(ratio - n) > 1e-9 * max(1.0, ratio):
            raise params.ConfigError(
                f"sensors.latency ({self.sensors.latency} s) must be a whole number of control periods "
                f"(simulation.control_period = {self.simulation.control_period} s); it is {ratio:.6g} periods")
        return n

    def ideal(self) -> PlantConfig:
        """This robot without what the model does not know: no unmodelled physics, no drive current
        limit, exact sensors (``biobiped hop --ideal``)."""
        return self.replace(**IDEAL_ROBOT)

    def unidentified(self) -> PlantConfig:
        """This config with no identified losses (section ``identified`` at its defaults): the
        paper's inverse. The simulated robot's own equilibria and the paper's excitation use it."""
        return self.replace(**{f"identified.{f.name}": getattr(Identified(), f.name)
                               for f in dataclasses.fields(Identified)})

    def structure(self, name: str) -> TorsionalSEA | MonoStructure | BiStructure:
        """The config of a structure by its leg-less name (``vas``, ``gl_ilio``, ...)."""
        if name not in STRUCTURES:
            raise KeyError(f"unknown structure {name!r}; valid: {', '.join(STRUCTURES)}")
        return getattr(self.structures, name)

    def replace(self, **flat: object) -> PlantConfig:
        """A copy with dotted keys changed, validated: ``cfg.replace(**{"motor.gear_ratio": 50})``."""
        nested = params.unflatten(params.flatten(self))
        nested = params.merge(nested, params.unflatten(flat))
        return params.build(PlantConfig, nested, "replace:")


def default_config_path() -> pathlib.Path:
    """``config/biobiped1.yaml`` of the installed package share, or of the source tree."""
    try:
        from ament_index_python.packages import get_package_share_directory  # noqa: PLC0415

        share = pathlib.Path(get_package_share_directory("biobiped_model")) / "config" / "biobiped1.yaml"
        if share.exists():
            return share
    except Exception:  # noqa: BLE001  (no ament index: running from the source tree)
        pass
    return pathlib.Path(__file__).resolve().parents[3] / "config" / "biobiped1.yaml"


DEFAULT_ROBOT = "hardware"


def robots_path() -> pathlib.Path:
    """``config/robots.yaml``: the named robots, beside the params file."""
    return default_config_path().with_name("robots.yaml")


def named_robots(path: str | pathlib.Path | None = None) -> dict[str, dict[str, object]]:
    """The named robots of ``config/robots.yaml`` (or ``path``): {name: {dotted key: value}}, each
    key one that only the simulated robot has (sections ``unmodelled`` and ``drive``).

    Raises:
        ConfigError: the file is missing or malformed, or names a key of another section.
    """
    import yaml  # noqa: PLC0415

    path = pathlib.Path(path) if path is not None else robots_path()
    try:
        doc = yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError) as err:
        raise params.ConfigError(f"{path}: cannot read the named robots ({err})") from None
    robots = doc.get("robots") if isinstance(doc, dict) else None
    if not isinstance(robots, dict) or not robots:
        raise params.ConfigError(f"{path}: expected a mapping 'robots: {{name: {{key: value}}}}'")
    for name, settings in robots.items():
        if not isinstance(settings, dict):
            raise params.ConfigError(f"{path}: robot {name!r}: expected a mapping of dotted keys to values")
        for key in settings:
            if str(key).split(".")[0] not in ("unmodelled", "drive"):
                raise params.ConfigError(f"{path}: robot {name!r}: {key} is not the simulated robot's own "
                                         "(a named robot sets unmodelled.* and drive.* only)")
    return robots


def named_robot(config: PlantConfig, name: str, path: str | pathlib.Path | None = None) -> PlantConfig:
    """``config``'s robot as the named robot ``name`` of :func:`named_robots` (validated)."""
    robots = named_robots(path)
    if name not in robots:
        raise params.ConfigError(f"--robot {name!r}: valid are {', '.join(robots)} ({path or robots_path()})")
    try:
        return config.replace(**robots[name])
    except params.ConfigError as err:
        raise params.ConfigError(f"robot {name} ({path or robots_path()}): {err}") from None


def load_plant_config(path: str | pathlib.Path | None = None,
                      overrides: Iterable[str] = ()) -> PlantConfig:
    """Loads the plant config from a params file (default: ``config/biobiped1.yaml``).

    Args:
        path: ROS params file; its ``/**`` section holds the plant parameters.
        overrides: ``KEY=VALUE`` dotted overrides (``structures.vas.stiffness=12e3``).

    Raises:
        ConfigError: naming the file, the key, the value and the valid range.
    """
    return params.load(PlantConfig, default_config_path() if path is None else path, overrides)

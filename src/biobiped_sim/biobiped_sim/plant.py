"""The BioBiped1 plant: the MuJoCo model with its full actuation, as a stepping API.

A physics step is ``mj_step1`` (kinematics and velocities at the current state), then the forces
MuJoCo cannot express natively — the u-SEA cables and the paper's contact law — evaluated on that
state and applied as generalized forces, then ``mj_step2`` (drives, acceleration, integration).
That is exactly how MuJoCo treats its own passive springs, so the explicit and native parts of the
model are evaluated at the same instant. The step runs compiled (:mod:`biobiped_sim.kernel`, which
calls the cable and contact laws); this class owns the model, the data and the arrays it works on,
as the kernel's named records. Command validation is :mod:`biobiped_sim.commands`, the read-out's
layout :mod:`biobiped_sim.readout`.

The drive of each motor executes its command at the physics rate (docs/architecture.md, "Drives"): MuJoCo's
actuator carries u_ff + kp theta_d + kd theta_dot_d as control and -kp theta - kd theta_dot as
bias, so the stiff velocity feedback is integrated implicitly (``implicitfast``), and the supply
saturation is the actuator's force range.

Typical use::

    plant = Plant(config)
    plant.reset("q_flex")
    plant.set_command(plant.hold_command("q_flex"))
    for _ in range(1000):
        plant.advance()          # one control period
    plant.foot_forces()
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from typing import NamedTuple

import mujoco
import numpy as np

from biobiped_model.actuation import Actuation
from biobiped_model.config import PlantConfig
from biobiped_model.contact import PaperContact
from biobiped_model.geometry import cable_paths
from biobiped_model.motor import VOLTAGE, MotorCommand, MotorModel
from biobiped_sim import kernel, readout
from biobiped_sim.commands import FIELDS, CommandError, CommandRows, status_error, value_block
from biobiped_sim.errors import SimError
from biobiped_sim.mjcf import winding
from biobiped_sim.model import compile_model
from biobiped_sim.statics import StandingPose

__all__ = ["CommandError", "MotorCommand", "Plant", "PlantDiverged", "TendonState"]


class PlantDiverged(SimError, RuntimeError):
    """The simulation produced non-finite state or MuJoCo reported a warning."""


@dataclasses.dataclass(frozen=True)
class TendonState:
    name: tuple[str, ...]
    elongation: np.ndarray   # [m] (b-SEA: theta - q [rad])
    force: np.ndarray        # [N] (b-SEA: torque [N m])
    slack: np.ndarray        # bool


class PlantBinding(NamedTuple):
    """A plant's compiled records (:meth:`Plant.binding`)."""

    model: int                   # MjModel address
    data: int                    # MjData address
    mj: kernel.MjViews
    law: kernel.ContactLaw
    contact: kernel.ContactState
    qfrc_bias: np.ndarray        # MjData.qfrc_bias (nv,)
    joint_qpos: np.ndarray       # int64 (joints,)
    joint_dof: np.ndarray        # int64 (joints,)
    base_qpos: int               # the slide's
    base_dof: int
    motor_dof: np.ndarray        # int64 (motors,)


class Plant:
    """BioBiped1 on its rig, stepped at the physics rate and read per control period."""

    def __init__(self, config: PlantConfig, rigid: bool = False):
        """Builds the plant.

        Args:
            config: The plant configuration.
            rigid: The paper's rigid model (Step 1): same bodies, masses and contact, but every
                elastic structure removed; the joints are driven by :meth:`set_joint_pd` instead,
                and :meth:`elastic_joint_torques` reports the torques that PD applies.
        """
        self.config = config
        self.rigid = rigid
        self.model, self.index, self.standing = compile_model(config)
        if rigid:
            self.model.tendon_stiffness[:] = 0.0
        self.data = mujoco.MjData(self.model)
        self.motor = MotorModel(config.motor)
        self.actuation = Actuation(config)
        self.substeps = config.simulation.substeps
        self.dt = config.simulation.physics_step
        self.control_period = config.simulation.control_period
        m, d, idx = self.model, self.data, self.index
        paths = cable_paths(config)
        n_motor, n_point = len(idx.motor_names), len(idx.contact_site)
        self._paper_contact = config.contact.model == "paper"
        self.contact = PaperContact(config.contact, n_point)
        self._rows = CommandRows(idx.motor_names)
        self.motor_energy = np.zeros(n_motor)
        self.copper_loss = np.zeros(n_motor)
        self.step_current = np.zeros(n_motor)
        self._period_torque = np.zeros(n_motor)
        self._flags = np.zeros(2, dtype=np.bool_)    # [prepared, contact state pending]

        # What the compiled step works on (biobiped_sim.kernel's records), all updated in place.
        self._mj = kernel.MjViews(d.qpos, d.qvel, d.ten_length, d.ten_velocity, d.ten_J.reshape(-1), d.site_xpos, d.sensordata,
                                  d.qfrc_applied, d.qfrc_passive, d.xpos, d.actuator_force)
        # MuJoCo keeps tendon Jacobians sparse (row pattern in the model): where each cable's
        # entries sit in data.ten_J, which dof each is, and which cable it belongs to.
        entries = [np.arange(m.ten_J_rowadr[t], m.ten_J_rowadr[t] + m.ten_J_rownnz[t]) for t in idx.cable_tendon]
        jac_entry = np.concatenate(entries) if entries else np.zeros(0, int)
        leg_name = [n.split("_", 1)[1] for n in idx.cable_names]
        wound = idx.cable_motor >= 0
        u = config.unmodelled
        self._cables = kernel.Cables(
            tendon=idx.cable_tendon.astype(np.int64),
            motor_qpos=np.where(wound, idx.output_qpos[idx.cable_motor], -1).astype(np.int64),
            motor_dof=np.where(wound, idx.output_dof[idx.cable_motor], -1).astype(np.int64),
            rest_length=np.array([paths[n].rest_length for n in leg_name]),
            stiffness=np.array([paths[n].stiffness for n in leg_name]), spool_radius=float(config.motor.spool_radius),
            damping=0.0 if rigid else float(u.cable_damping),
            wrap_friction=0.0 if rigid else float(u.cable_guide_friction * np.radians(u.cable_wrap_deg)),
            slide_velocity=float(u.cable_slide_velocity), rigid=bool(rigid), jac_entry=jac_entry.astype(np.int64),
            jac_col=(m.ten_J_colind[jac_entry] if entries else np.zeros(0, int)).astype(np.int64),
            jac_owner=np.concatenate([np.full(len(e), k) for k, e in enumerate(entries)]).astype(np.int64)
            if entries else np.zeros(0, np.int64))
        c = config.contact
        self._law = kernel.ContactLaw(
            on=self._paper_contact, params=np.array([c.stiffness, c.damping, c.tangential_stiffness,
                                                     c.tangential_damping, c.mu_static, c.mu_kinetic,
                                                     c.stiction_velocity]),
            site=idx.contact_site.astype(np.int64), velocity_adr=idx.contact_velocity_adr.astype(np.int64),
            body=idx.contact_body.astype(np.int32), zero3=np.zeros(3))
        self._pending = kernel.ContactState(np.zeros(n_point), np.zeros(n_point, np.bool_),
                                            np.zeros(n_point, np.bool_), np.zeros(n_point))
        self._pd = kernel.JointPD(False, np.zeros((5, len(idx.joint_names))), idx.joint_qpos.astype(np.int64),
                                  idx.joint_dof.astype(np.int64))
        self._forces = kernel.Forces(np.zeros(len(idx.cable_names)), np.zeros(len(idx.cable_names)), np.zeros(m.nv),
                                     np.zeros(m.nv),
                                     np.zeros((n_point, 3)), np.zeros(m.nv))
        decay, lag, lag2 = winding(config)
        self.armature_current = np.zeros(n_motor)    # the state of the winding's current [A]
        self._drives = kernel.Drives(idx.drive_actuator.astype(np.int64), idx.emf_actuator.astype(np.int64),
                                     float(config.motor.torque_per_volt), float(self.motor.torque_per_amp),
                                     float(config.motor.armature_resistance), float(self.dt),
                                     bool(config.drive.limit_current), float(config.drive.current_limit),
                                     float(self.motor.back_emf_constant), float(config.motor.supply_voltage),
                                     idx.motor_dof.astype(np.int64), m.actuator_forcerange, float(1.0 - lag),
                                     float(lag), float(lag2), float(decay), self.armature_current,
                                     m.actuator_biasprm, np.zeros(n_motor), m.dof_frictionloss[idx.motor_dof].copy(),
                                     float(1.0 - config.unmodelled.gearbox_efficiency), m.dof_frictionloss)
        self._counters = kernel.Counters(np.zeros(n_motor), self.motor_energy, self.copper_loss, self.step_current,
                                         np.zeros(n_motor), np.zeros(n_motor), np.zeros(1, np.int64),
                                         self.armature_current)
        # the commands in force: mode, and the rows voltage, position, velocity, kp, kd, u_ff
        self._commands = kernel.Commands(np.full(n_motor, VOLTAGE, dtype=np.uint8), np.zeros((len(FIELDS), n_motor)))
        self._readout_index = readout.readout_index(idx, config, paths, self.motor)
        self._layout = readout.layout(idx)
        self._scratch = np.zeros(self._layout["base_velocity"].stop)
        self._biasprm = m.actuator_biasprm               # views of MjModel's and MjData's buffers
        self._warnings = d.warning.number                 # (iterating d.warning costs ~80 us)
        self._contact_state()                             # the contact state's arrays as the kernel takes them
        self._joint_qpos, self._joint_dof = idx.joint_qpos.astype(np.int64), idx.joint_dof.astype(np.int64)
        self._motor_dof = idx.motor_dof.astype(np.int64)
        # The compiled functions' entry points for exactly these records' types (kernel.bind): a
        # per-period call then skips numba's argument typing.
        self._advance = kernel.bind(kernel.advance, 1, True, self._flags, m._address, d._address, self._mj,
                                    self._cables, self._law, self._state, self._pending, self._pd, self._forces,
                                    self._drives, self._counters)
        self._readout = kernel.bind(kernel.readout, self._mj, self._forces, self._commands, self._counters,
                                    self._readout_index, self._scratch)
        self._load = kernel.bind(kernel.load_drives, self._commands, self._drives, d.ctrl, self._biasprm)
        self._apply = kernel.bind(kernel.apply_command, np.zeros(1, np.int64), np.zeros(1, np.uint8),
                                  np.zeros((len(FIELDS), 1)), self._commands)
        self.reset("q_flex")

    # ------------------------------------------------------------------ set-up
    def reset(self, keyframe: str = "q_flex") -> None:
        """Resets to a named keyframe (``q_flex``, ``q_ex``) at time 0, drives at 0 V."""
        key = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_KEY, keyframe)
        if key < 0:
            names = [self.model.key(i).name for i in range(self.model.nkey)]
            raise KeyError(f"unknown keyframe {keyframe!r}; valid: {', '.join(names)}")
        mujoco.mj_resetDataKeyframe(self.model, self.data, key)
        self._pd = self._pd._replace(on=False)
        self._forces.joint_qfrc[:] = 0.0
        self.data.time = 0.0
        self.contact.reset()
        if keyframe in self.standing:
            # The stick anchors that carry the pose's horizontal foot forces.
            pose = self.standing[keyframe]
            self.contact.anchor = pose.contact_anchor.copy()
            self.contact.in_contact = pose.contact_force[:, 2] > 0.0
        self.motor_energy[:] = 0.0
        self.copper_loss[:] = 0.0
        self.armature_current[:] = 0.0
        self.model.dof_frictionloss[self.index.motor_dof] = self._drives.friction
        self.start_period()
        self.set_command(MotorCommand.voltages(self.index.motor_names, np.zeros(len(self.index.motor_names))))
        self._flags[:] = False
        self._prepare()

    def set_state(self, q: Sequence[float] | None = None, theta: Sequence[float] | None = None,
                  q_dot: Sequence[float] | None = None, theta_dot: Sequence[float] | None = None,
                  base_height: float | None = None, base_velocity: float | None = None) -> None:
        """Sets parts of the state (joint and motor order as the read-outs) and re-evaluates it. With
        gearhead play, each output moves with its motor (keeping where it sits in the play)."""
        d, idx = self.data, self.index
        offset = d.qpos[idx.motor_qpos] - d.qpos[idx.output_qpos]
        for value, target, where in ((q, d.qpos, idx.joint_qpos), (theta, d.qpos, idx.motor_qpos),
                                     (q_dot, d.qvel, idx.joint_dof), (theta_dot, d.qvel, idx.motor_dof)):
            if value is not None:
                target[where] = np.asarray(value, float)
        if theta is not None:
            d.qpos[idx.output_qpos] = d.qpos[idx.motor_qpos] - offset
        if theta_dot is not None:
            d.qvel[idx.output_dof] = d.qvel[idx.motor_dof]
        if base_height is not None:
            d.qpos[idx.base_qpos] = base_height
        if base_velocity is not None:
            d.qvel[idx.base_dof] = base_velocity
        self.start_period()
        self._flags[:] = False
        self._prepare()

    def set_joint_pd(self, position: np.ndarray, velocity: np.ndarray, kp: np.ndarray, kd: np.ndarray,
                     feedforward: np.ndarray | float = 0.0) -> None:
        """Rigid model only: joint torques tau = ff + kp (q_d - q) + kd (q_dot_d - q_dot), evaluated
        every physics step (like a drive), held until the next call. Units N m/rad, N m s/rad."""
        if not self.rigid:
            raise RuntimeError("set_joint_pd drives the rigid model's joints; build Plant(config, rigid=True)")
        n = self._pd.setpoint.shape[1]
        for row, a in enumerate((position, velocity, kp, kd, feedforward)):
            self._pd.setpoint[row] = np.broadcast_to(np.asarray(a, float), (n,))
        self._pd = self._pd._replace(on=True)
        self._flags[0] = False

    def hold_command(self, keyframe: str = "q_flex") -> MotorCommand:
        """Impedance command holding a standing keyframe: its motor angles, the paper's PD gains,
        and the holding voltage as feedforward."""
        pose: StandingPose = self.standing[keyframe]
        kp, kd = self.gains()
        return MotorCommand.impedance(self.index.motor_names, pose.theta, 0.0, kp, kd, pose.voltage)

    def gains(self) -> tuple[np.ndarray, np.ndarray]:
        """The configured PD gains (kp [V/rad], kd [V s/rad]) in motor order."""
        return self.config.gains.per_motor(self.index.motor_names)

    # ------------------------------------------------------------------ commands
    def set_command(self, command: MotorCommand) -> None:
        """Applies motor commands; motors not named keep their previous command.

        Raises:
            CommandError: unknown or repeated motor names, arrays whose length differs from the
                names, an unknown mode, or a non-finite value (nothing is applied then).
        """
        self.set_command_values(command.name, command.mode, [getattr(command, f) for f in FIELDS])

    def set_command_values(self, names: Sequence[str], mode, values) -> None:
        """:meth:`set_command` from its parts: motor names, modes, and the value arrays (voltage,
        position, velocity, kp, kd, feedforward voltage) as a (6, n) float64 array or a list.

        Raises:
            CommandError: as :meth:`set_command`.
        """
        names = tuple(names)
        rows = self._rows.rows(names)
        mode, values = value_block(mode, values, len(names))
        # bound for what a decoded message gives (uint8 modes, a C-ordered block); else the dispatcher
        apply = self._apply if mode.dtype == np.uint8 and values.flags.c_contiguous else kernel.apply_command
        error = status_error(*apply(rows, mode, values, self._commands), names, mode, values)
        if error is not None:
            raise error
        self._load_drives()

    def _load_drives(self) -> None:
        self._load(self._commands, self._drives, self.data.ctrl, self._biasprm)

    # ------------------------------------------------------------------ stepping
    def _contact_state(self) -> None:
        """The contact state's record, with the current arrays (whoever assigned them, e.g.
        :meth:`reset`, as float64 / bool arrays of one entry per point)."""
        c = self.contact
        c.anchor = np.require(c.anchor, np.float64, "CW")       # C-contiguous, writeable (copied if not)
        c.sticking = np.require(c.sticking, np.bool_, "CW")
        c.in_contact = np.require(c.in_contact, np.bool_, "CW")
        c.slip_velocity = np.require(c.slip_velocity, np.float64, "CW")
        self._state = kernel.ContactState(c.anchor, c.sticking, c.in_contact, c.slip_velocity)

    def _prepare(self) -> None:
        """Kinematics at the current state and the explicitly computed forces on it."""
        if self._flags[0]:
            return
        self._contact_state()
        kernel.prepare(self.model._address, self.data._address, self._mj, self._cables, self._law, self._state,
                       self._pending, self._pd, self._forces, self._drives)
        self._flags[0], self._flags[1] = True, self._paper_contact

    def _run(self, steps: int, finish: bool) -> None:
        c, state = self.contact, self._state
        if not (c.anchor is state.anchor and c.sticking is state.sticking and c.in_contact is state.in_contact
                and c.slip_velocity is state.slip_velocity):
            self._contact_state()
        self._advance(steps, finish, self._flags, self.model._address, self.data._address, self._mj, self._cables,
                      self._law, self._state, self._pending, self._pd, self._forces, self._drives, self._counters)

    def binding(self) -> PlantBinding:
        """The compiled records of this plant, for compiled code outside the simulator that steps
        the same MuJoCo model (the planner's prescribed Step 1, :mod:`biobiped_planning.prescribed`):
        MuJoCo's addresses, the buffers' views, the contact law and its state (current: refreshed
        here), and the index arrays. Valid while the plant lives."""
        idx = self.index
        self._contact_state()
        return PlantBinding(self.model._address, self.data._address, self._mj, self._law, self._state,
                            self.data.qfrc_bias, self._joint_qpos, self._joint_dof, int(idx.base_qpos),
                            int(idx.base_dof), self._motor_dof)

    def step(self) -> None:
        """One physics step."""
        self._run(1, False)

    def advance(self, periods: int = 1) -> None:
        """Advances ``periods`` control periods (each an integer number of physics steps).

        Raises:
            PlantDiverged: the state became non-finite or MuJoCo raised a warning.
        """
        self.start_period()
        self._run(periods * self.substeps, True)
        self._period_torque = self._counters.torque_sum / (periods * self.substeps)
        if not kernel.healthy(self._mj.qpos, self._mj.qvel, self._warnings):
            self.check()

    def start_period(self) -> None:
        """Zeroes the sums the read-out's u and i are the means of (:meth:`advance` does, first):
        after it, :meth:`step` by :meth:`step` they are the means over the steps since."""
        c = self._counters
        c.torque_sum[:] = 0.0
        c.voltage_sum[:] = 0.0
        c.current_sum[:] = 0.0
        c.steps[0] = 0

    def check(self) -> None:
        """Raises :class:`PlantDiverged` on non-finite state or any MuJoCo warning."""
        d = self.data
        if not (np.all(np.isfinite(d.qpos)) and np.all(np.isfinite(d.qvel))):
            raise PlantDiverged(f"non-finite state at t = {d.time:.6f} s")
        counts = self._warnings
        if counts.any():
            i = int(counts.nonzero()[0][0])
            raise PlantDiverged(f"MuJoCo warning {mujoco.mjtWarning(i).name} ({int(counts[i])}x) by "
                                f"t = {d.time:.6f} s")

    # ------------------------------------------------------------------ reading
    @property
    def time(self) -> float:
        return float(self.data.time)

    def joint_positions(self) -> np.ndarray:
        """q (6,) [rad]."""
        return self.data.qpos[self.index.joint_qpos].copy()

    def joint_velocities(self) -> np.ndarray:
        """q_dot (6,) [rad/s]."""
        return self.data.qvel[self.index.joint_dof].copy()

    def elastic_joint_torques(self) -> np.ndarray:
        """tau_e,J (6,): what all elastic structures apply to the joints now [N m]."""
        return self._read("joint_effort")

    def motor_positions(self) -> np.ndarray:
        """theta (6,), output side [rad]."""
        return self.data.qpos[self.index.motor_qpos].copy()

    def motor_velocities(self) -> np.ndarray:
        """theta_dot (6,), output side [rad/s]."""
        return self.data.qvel[self.index.motor_dof].copy()

    def motor_voltages(self) -> np.ndarray:
        """The voltage each drive applied (after saturation), its mean over the last :meth:`advance`
        (what it applies now before any) [V]."""
        return self._read("motor_voltage")

    def motor_currents(self) -> np.ndarray:
        """Armature currents, their mean over the last :meth:`advance` (now before any) [A]."""
        return self._read("motor_current")

    def motor_torques(self) -> np.ndarray:
        """Output-side motor torques n_g k_t i, i as :meth:`motor_currents` [N m]."""
        return self._read("motor_torque")

    def mean_motor_torques(self) -> np.ndarray:
        """Output-side motor torques averaged over the last :meth:`advance` [N m]: what the drive
        delivered over the period (the instantaneous value jumps when a new command arrives)."""
        return self._period_torque.copy()

    def motor_loads(self) -> np.ndarray:
        """tau_e,M (6,): the transmission torque the elastic structures put on each motor [N m]."""
        dof = self.index.output_dof
        elastic = self.data.qfrc_passive[dof] + self.model.dof_damping[dof] * self.data.qvel[dof]
        return -(elastic + self._forces.cable_qfrc[dof])

    def tendon_states(self) -> TendonState:
        """Per enabled structure: elongation, force, slack."""
        r = self.readout(self._scratch)
        L = self._layout
        return TendonState(self.index.structure_names, r[L["tendon_elongation"]].copy(), r[L["tendon_force"]].copy(),
                           r[L["tendon_slack"]] != 0.0)

    def readout_layout(self) -> dict[str, slice]:
        """Where each quantity sits in :meth:`readout`'s array (:mod:`biobiped_sim.readout`)."""
        return dict(self._layout)

    def readout(self, out: np.ndarray | None = None) -> np.ndarray:
        """All the read-outs of the current state in one array (:meth:`readout_layout`), equal to
        what the read-out methods return, at a fraction of their cost."""
        if out is None:
            out = np.zeros(self._layout["base_velocity"].stop)
        forces = self._forces if self._paper_contact else self._forces._replace(contact_force=self.contact_forces())
        self._readout(self._mj, forces, self._commands, self._counters, self._readout_index, out)
        return out

    def contact_forces(self) -> np.ndarray:
        """Ground reaction force on each contact point (heel, toe per foot), (4, 3) world [N]."""
        if self._paper_contact:
            return self._forces.contact_force.copy()
        out = np.zeros((len(self.index.contact_site), 3))
        wrench = np.zeros(6)
        geoms = [self.model.geom(n).id for n in self.index.contact_names]
        for i in range(self.data.ncon):
            con = self.data.contact[i]
            for row, g in enumerate(geoms):
                if g in (con.geom1, con.geom2):
                    mujoco.mj_contactForce(self.model, self.data, i, wrench)
                    frame = con.frame.reshape(3, 3)
                    f = frame.T @ wrench[:3]
                    out[row] += f if g == con.geom2 else -f
        return out

    def foot_forces(self) -> tuple[np.ndarray, np.ndarray]:
        """Per foot (left, right): in-contact flag (2,) and ground reaction force (2, 3) [N]."""
        r = self.readout(self._scratch)
        return r[self._layout["foot_in_contact"]] != 0.0, r[self._layout["foot_force"]].reshape(2, 3).copy()

    def _read(self, name: str) -> np.ndarray:
        """One quantity of :meth:`readout`."""
        return self.readout(self._scratch)[self._layout[name]].copy()

    def base_height(self) -> float:
        """Hip height above the ground [m]."""
        return float(self.data.xpos[self.index.trunk_body][2])

    def base_velocity(self) -> float:
        """Vertical velocity of the trunk [m/s]."""
        return float(self.data.qvel[self.index.base_dof]) if self.index.base_dof is not None else 0.0

    @property
    def electrical_energy(self) -> float:
        """Electrical energy drawn by all drives since the last reset [J] (integrated per physics step)."""
        return float(np.sum(self.motor_energy))

    def total_mass(self) -> float:
        return float(np.sum(self.model.body_mass))

    def mechanical_energy(self) -> float:
        """Kinetic + gravitational + elastic energy [J] (the elastic part from the analytic model)."""
        m, d = self.model, self.data
        mujoco.mj_fwdPosition(m, d)
        kinetic = 0.5 * float(d.qvel @ self._mass_times(d.qvel))
        gravity = -float(np.sum(m.body_mass * (d.xipos @ m.opt.gravity)))
        elastic = float(self.actuation.energy(self.joint_positions(), self.motor_positions()))
        return kinetic + gravity + elastic

    def _mass_times(self, v: np.ndarray) -> np.ndarray:
        out = np.zeros(self.model.nv)
        mujoco.mj_mulM(self.model, self.data, out, v)
        return out

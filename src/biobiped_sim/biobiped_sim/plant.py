"""The BioBiped1 plant: the MuJoCo model with its full actuation, as a stepping API.

A physics step is ``mj_step1`` (kinematics and velocities at the current state), then the forces
MuJoCo cannot express natively — the u-SEA cables and the paper's contact law — evaluated on that
state and applied as generalized forces, then ``mj_step2`` (drives, acceleration, integration).
That is exactly how MuJoCo treats its own passive springs, so the explicit and native parts of the
model are evaluated at the same instant. The step runs compiled (:mod:`biobiped_sim.kernel`, which
holds the cable and contact laws); this class owns the model, the data and the arrays it works on.

The drive of each motor executes its command at the physics rate (DESIGN.md §7): MuJoCo's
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

import mujoco
import numpy as np

from biobiped_sim import kernel
from biobiped_model.actuation import Actuation
from biobiped_model.config import PlantConfig
from biobiped_model.contact import PaperContact
from biobiped_model.geometry import cable_paths
from biobiped_sim.model import ModelIndex, compile_model
from biobiped_model.motor import IMPEDANCE, VOLTAGE, MotorCommand, MotorModel, drive_voltage  # noqa: F401
from biobiped_sim.statics import StandingPose


class CommandError(ValueError):
    """A motor command is malformed (names, lengths, modes, non-finite values)."""


class PlantDiverged(RuntimeError):
    """The simulation produced non-finite state or MuJoCo reported a warning."""


@dataclasses.dataclass(frozen=True)
class TendonState:
    name: tuple[str, ...]
    elongation: np.ndarray   # [m] (b-SEA: theta - q [rad])
    force: np.ndarray        # [N] (b-SEA: torque [N m])
    slack: np.ndarray        # bool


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
        idx = self.index
        paths = self._paths = cable_paths(config)
        leg_name = [n.split("_", 1)[1] for n in idx.usea_names]
        self._usea_rest = np.array([paths[n].rest_length for n in leg_name])
        self._usea_stiffness = np.array([paths[n].stiffness for n in leg_name])
        self._usea_motor_qpos = idx.motor_qpos[idx.usea_motor]
        self._usea_motor_dof = idx.motor_dof[idx.usea_motor]
        self._spool = config.motor.spool_radius
        # MuJoCo keeps tendon Jacobians sparse (row pattern in the model): where each u-SEA's
        # entries sit in data.ten_J, which dof each is, and which u-SEA it belongs to.
        m = self.model
        entries = [np.arange(m.ten_J_rowadr[t], m.ten_J_rowadr[t] + m.ten_J_rownnz[t]) for t in idx.usea_tendon]
        self._usea_jac_entries = np.concatenate(entries) if entries else np.zeros(0, int)
        self._usea_jac_cols = m.ten_J_colind[self._usea_jac_entries] if entries else np.zeros(0, int)
        self._usea_jac_owner = np.concatenate([np.full(len(e), k) for k, e in enumerate(entries)]) \
            if entries else np.zeros(0, int)
        self._g_per_volt = config.motor.torque_per_volt
        self._paper_contact = config.contact.model == "paper"
        self.contact = PaperContact(config.contact, len(idx.contact_site))
        n_motor = len(idx.motor_names)
        # the commands in force: mode, and the rows voltage, position, velocity, kp, kd, u_ff
        self._cmd_mode = np.full(n_motor, VOLTAGE, dtype=np.uint8)
        self._cmd_values = np.zeros((len(MotorCommand.ARRAYS) - 1, n_motor))
        self._usea_qfrc = np.zeros(self.model.nv)
        self._contact_qfrc = np.zeros(self.model.nv)
        self._contact_force = np.zeros((len(idx.contact_site), 3))
        self._usea_tension = np.zeros(len(idx.usea_names))
        self._joint_pd = np.zeros((5, 6))            # rigid model: rows q_d, q_dot_d, kp, kd, ff
        self._joint_pd_on = False
        self._joint_qfrc = np.zeros(self.model.nv)
        self._torque_sum = np.zeros(n_motor)
        self._period_torque = np.zeros(n_motor)
        self._flags = np.zeros(2, dtype=np.bool_)    # [prepared, contact state pending]
        self._command_rows: dict[tuple[str, ...], np.ndarray] = {}
        self.motor_energy = np.zeros(n_motor)
        self.copper_loss = np.zeros(n_motor)
        self.step_current = np.zeros(n_motor)
        # What the compiled step (biobiped_sim.kernel) works on: MjData's buffers (MuJoCo does not
        # move them), the u-SEA and contact set-up, and the plant's own arrays, all updated in place.
        d = self.data
        self._mj = (d.qpos, d.qvel, d.ten_length, d.ten_J.reshape(-1), d.site_xpos, d.sensordata, d.qfrc_applied)
        self._usea = (idx.usea_tendon.astype(np.int64), self._usea_motor_qpos.astype(np.int64),
                      self._usea_motor_dof.astype(np.int64), self._usea_rest, self._usea_stiffness,
                      float(self._spool), bool(rigid), self._usea_jac_entries.astype(np.int64),
                      self._usea_jac_cols.astype(np.int64), self._usea_jac_owner.astype(np.int64))
        c = config.contact
        n_point = len(idx.contact_site)
        self._contact_params = np.array([c.stiffness, c.damping, c.tangential_stiffness, c.tangential_damping,
                                         c.mu_static, c.mu_kinetic, c.stiction_velocity])
        self._pending = (np.zeros(n_point), np.zeros(n_point, np.bool_), np.zeros(n_point, np.bool_),
                         np.zeros(n_point))
        self._contact_static = (self._paper_contact, self._contact_params, idx.contact_site.astype(np.int64),
                                idx.contact_velocity_adr.astype(np.int64), idx.contact_body.astype(np.int32),
                                np.zeros(3))
        self._joint = (self._joint_pd, idx.joint_qpos.astype(np.int64), idx.joint_dof.astype(np.int64))
        self._out = (self._usea_tension, self._usea_qfrc, self._contact_qfrc, self._contact_force, self._joint_qfrc)
        self._drives = (d.actuator_force, idx.drive_actuator.astype(np.int64), idx.emf_actuator.astype(np.int64),
                        float(self._g_per_volt), float(self.motor.torque_per_amp),
                        float(config.motor.armature_resistance), float(self.dt))
        self._readout_args = self._readout_layout_args()
        self._layout = self.readout_layout()
        self._scratch = np.zeros(self._layout["base_velocity"].stop)
        self._biasprm = self.model.actuator_biasprm       # views of MjModel's and MjData's buffers
        self._warnings = self.data.warning.number          # (iterating d.warning costs ~80 us)
        self.reset("q_flex")

    # ------------------------------------------------------------------ set-up
    def reset(self, keyframe: str = "q_flex") -> None:
        """Resets to a named keyframe (``q_flex``, ``q_ex``) at time 0, drives at 0 V."""
        key = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_KEY, keyframe)
        if key < 0:
            names = [self.model.key(i).name for i in range(self.model.nkey)]
            raise KeyError(f"unknown keyframe {keyframe!r}; valid: {', '.join(names)}")
        mujoco.mj_resetDataKeyframe(self.model, self.data, key)
        self._joint_pd_on = False
        self._joint_qfrc[:] = 0.0
        self.data.time = 0.0
        self.contact.reset()
        if keyframe in self.standing:
            # The stick anchors that carry the pose's horizontal foot forces.
            pose = self.standing[keyframe]
            self.contact.anchor = pose.contact_anchor.copy()
            self.contact.in_contact = pose.contact_force[:, 2] > 0.0
        self.motor_energy[:] = 0.0
        self.copper_loss[:] = 0.0
        self.set_command(MotorCommand.voltages(self.index.motor_names, np.zeros(len(self.index.motor_names))))
        self._flags[:] = False
        self._prepare()

    def set_state(self, q: Sequence[float] | None = None, theta: Sequence[float] | None = None,
                  q_dot: Sequence[float] | None = None, theta_dot: Sequence[float] | None = None,
                  base_height: float | None = None, base_velocity: float | None = None) -> None:
        """Sets parts of the state (joint and motor order as the read-outs) and re-evaluates it."""
        d, idx = self.data, self.index
        for value, target, where in ((q, d.qpos, idx.joint_qpos), (theta, d.qpos, idx.motor_qpos),
                                     (q_dot, d.qvel, idx.joint_dof), (theta_dot, d.qvel, idx.motor_dof)):
            if value is not None:
                target[where] = np.asarray(value, float)
        if base_height is not None:
            d.qpos[idx.base_qpos] = base_height
        if base_velocity is not None:
            d.qvel[idx.base_dof] = base_velocity
        self._flags[:] = False
        self._prepare()

    def set_joint_pd(self, position: np.ndarray, velocity: np.ndarray, kp: np.ndarray, kd: np.ndarray,
                     feedforward: np.ndarray | float = 0.0) -> None:
        """Rigid model only: joint torques tau = ff + kp (q_d - q) + kd (q_dot_d - q_dot), evaluated
        every physics step (like a drive), held until the next call. Units N m/rad, N m s/rad."""
        if not self.rigid:
            raise RuntimeError("set_joint_pd drives the rigid model's joints; build Plant(config, rigid=True)")
        for row, a in enumerate((position, velocity, kp, kd, feedforward)):
            self._joint_pd[row] = np.broadcast_to(np.asarray(a, float), (6,))
        self._joint_pd_on = True
        self._flags[0] = False

    def hold_command(self, keyframe: str = "q_flex") -> MotorCommand:
        """Impedance command holding a standing keyframe: its motor angles, the paper's PD gains,
        and the holding voltage as feedforward."""
        pose: StandingPose = self.standing[keyframe]
        kp, kd = self.gains()
        return MotorCommand.impedance(self.index.motor_names, pose.theta, 0.0, kp, kd, pose.voltage)

    def gains(self) -> tuple[np.ndarray, np.ndarray]:
        """The configured PD gains (kp [V/rad], kd [V s/rad]) in motor order."""
        types = [n.split("_")[1] for n in self.index.motor_names]
        return (np.array([self.config.gains.of(t).kp for t in types]),
                np.array([self.config.gains.of(t).kd for t in types]))

    # ------------------------------------------------------------------ commands
    def set_command(self, command: MotorCommand) -> None:
        """Applies motor commands; motors not named keep their previous command.

        Raises:
            CommandError: unknown or repeated motor names, arrays whose length differs from the
                names, an unknown mode, or a non-finite value (nothing is applied then).
        """
        self.set_command_values(command.name, command.mode, [getattr(command, f) for f in MotorCommand.ARRAYS[1:]])

    def set_command_values(self, names: Sequence[str], mode, values) -> None:
        """:meth:`set_command` from its parts: motor names, modes, and the value arrays (voltage,
        position, velocity, kp, kd, feedforward voltage) as a (6, n) float64 array or a list.

        Raises:
            CommandError: as :meth:`set_command`.
        """
        names = tuple(names)
        rows = self._command_rows.get(names)
        if rows is None:
            if len(set(names)) != len(names):
                raise CommandError(f"motor command names repeat a motor: {list(names)}")
            try:
                rows = np.array([self.index.motor_index(n) for n in names], dtype=np.int64)
            except KeyError as err:
                raise CommandError(str(err.args[0])) from None
            if len(self._command_rows) < 64:              # the few name lists a controller sends
                self._command_rows[names] = rows
        n = len(names)
        mode = np.asarray(mode)
        fields = len(MotorCommand.ARRAYS) - 1
        if not (isinstance(values, np.ndarray) and values.dtype == np.float64 and values.shape == (fields, n)):
            try:
                block = np.array(values, dtype=np.float64)
            except (TypeError, ValueError):                   # uneven lengths, or not numbers
                block = None
            if block is None or block.shape != (fields, n):
                self._explain_shape(mode, values, n)
            values = block
        if mode.shape != (n,) or mode.dtype.kind not in "biu":
            self._explain_shape(mode, values, n)
        status, field, i = kernel.apply_command(rows, mode, values, self._cmd_mode, self._cmd_values)
        if status == 1:
            raise CommandError(f"motor {names[i]!r}: unknown mode {int(mode[i])}; "
                               f"valid: VOLTAGE={VOLTAGE}, IMPEDANCE={IMPEDANCE}")
        if status == 2:
            raise CommandError(f"motor {names[i]!r}: field '{MotorCommand.ARRAYS[1 + field]}' is "
                               f"{float(values[field, i])!r}; every value must be finite")
        self._load_drives()

    @staticmethod
    def _explain_shape(mode, values, n: int) -> None:
        """Raises the :class:`CommandError` for command fields that are not one number per name."""
        values = list(values)
        if len(values) != len(MotorCommand.ARRAYS) - 1:
            raise CommandError(f"motor command has {len(values)} value arrays; it needs one each of "
                               f"{', '.join(MotorCommand.ARRAYS[1:])}")
        for field, value in zip(MotorCommand.ARRAYS, [mode, *values]):
            try:
                value = np.asarray(value) if field == "mode" else np.asarray(value, dtype=float)
            except (TypeError, ValueError):
                raise CommandError(f"motor command field '{field}' holds values that are not numbers") from None
            if value.shape != (n,):
                raise CommandError(f"motor command field '{field}' has {value.size} values for "
                                   f"{n} motors; it must have one per name")
            if field == "mode" and value.dtype.kind not in "biu":
                raise CommandError(f"motor command field 'mode' holds {value.dtype} values, not integers")
        raise CommandError("motor command fields are not one number per name")   # not reached

    def _load_drives(self) -> None:
        kernel.load_drives(self._cmd_mode, self._cmd_values, self._drives[1], float(self._g_per_volt),
                           self.data.ctrl, self._biasprm)

    # ------------------------------------------------------------------ stepping
    def _contact(self) -> tuple:
        """The contact arguments of the compiled step, with the current state's arrays (whoever
        assigned them, e.g. :meth:`reset`, as float64 / bool arrays of one entry per point)."""
        c = self.contact
        c.anchor = np.ascontiguousarray(c.anchor, dtype=np.float64)
        c.sticking = np.ascontiguousarray(c.sticking, dtype=np.bool_)
        c.in_contact = np.ascontiguousarray(c.in_contact, dtype=np.bool_)
        c.slip_velocity = np.ascontiguousarray(c.slip_velocity, dtype=np.float64)
        return (*self._contact_static, (c.anchor, c.sticking, c.in_contact, c.slip_velocity), self._pending)

    def _prepare(self) -> None:
        """Kinematics at the current state and the explicitly computed forces on it."""
        if self._flags[0]:
            return
        kernel.prepare(self.model._address, self.data._address, self._mj, self._usea, self._contact(),
                       (self._joint_pd_on, *self._joint), self._out)
        self._flags[0], self._flags[1] = True, self._paper_contact

    def _run(self, steps: int, finish: bool) -> None:
        kernel.advance(steps, finish, self._flags, self.model._address, self.data._address, self._mj, self._usea,
                       self._contact(), (self._joint_pd_on, *self._joint), self._out, self._drives,
                       (self._torque_sum, self.motor_energy, self.copper_loss, self.step_current))

    def step(self) -> None:
        """One physics step."""
        self._run(1, False)

    def advance(self, periods: int = 1) -> None:
        """Advances ``periods`` control periods (each an integer number of physics steps).

        Raises:
            PlantDiverged: the state became non-finite or MuJoCo raised a warning.
        """
        self._torque_sum[:] = 0.0
        self._run(periods * self.substeps, True)
        self._period_torque = self._torque_sum / (periods * self.substeps)
        if not kernel.healthy(self._mj[0], self._mj[1], self._warnings):
            self.check()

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
        """The voltage each drive applies now (after saturation) [V]."""
        return self._read("motor_voltage")

    def motor_currents(self) -> np.ndarray:
        """Armature currents [A]."""
        return self._read("motor_current")

    def motor_torques(self) -> np.ndarray:
        """Output-side motor torques n_g k_t i [N m]."""
        return self._read("motor_torque")

    def mean_motor_torques(self) -> np.ndarray:
        """Output-side motor torques averaged over the last :meth:`advance` [N m]: what the drive
        delivered over the period (the instantaneous value jumps when a new command arrives)."""
        return self._period_torque.copy()

    def motor_loads(self) -> np.ndarray:
        """tau_e,M (6,): the transmission torque the elastic structures put on each motor [N m]."""
        dof = self.index.motor_dof
        elastic = self.data.qfrc_passive[dof] + self.model.dof_damping[dof] * self.data.qvel[dof]
        return -(elastic + self._usea_qfrc[dof])

    def tendon_states(self) -> TendonState:
        """Per enabled structure: elongation, force, slack."""
        r = self.readout(self._scratch)
        L = self._layout
        return TendonState(self.index.structure_names, r[L["tendon_elongation"]].copy(), r[L["tendon_force"]].copy(),
                           r[L["tendon_slack"]] != 0.0)

    # The read-out of everything at once (what the state messages carry), compiled
    READOUT = (("joint_position", "joint"), ("joint_velocity", "joint"), ("joint_effort", "joint"),
               ("motor_position", "motor"), ("motor_velocity", "motor"), ("motor_voltage", "motor"),
               ("motor_current", "motor"), ("motor_torque", "motor"), ("motor_energy", "motor"),
               ("tendon_elongation", "structure"), ("tendon_force", "structure"), ("tendon_slack", "structure"),
               ("foot_in_contact", "foot"), ("foot_force", "foot3"), ("base_height", "one"),
               ("base_velocity", "one"))

    def readout_layout(self) -> dict[str, slice]:
        """Where each quantity sits in :meth:`readout`'s array: joint_position, joint_velocity,
        joint_effort (the read-outs q, q_dot, tau_e,J); motor_position, motor_velocity,
        motor_voltage, motor_current, motor_torque, motor_energy; tendon_elongation, tendon_force,
        tendon_slack (1.0 slack); foot_in_contact (1.0 in contact), foot_force (left x, y, z, right
        x, y, z); base_height, base_velocity."""
        idx = self.index
        size = {"joint": len(idx.joint_names), "motor": len(idx.motor_names), "structure": len(idx.structure_names),
                "foot": 2, "foot3": 6, "one": 1}
        layout, at = {}, 0
        for name, kind in self.READOUT:
            layout[name] = slice(at, at + size[kind])
            at += size[kind]
        return layout

    def readout(self, out: np.ndarray | None = None) -> np.ndarray:
        """All the read-outs of the current state in one array (:meth:`readout_layout`), equal to
        what the read-out methods return, at a fraction of their cost."""
        if out is None:
            out = np.zeros(self._layout["base_velocity"].stop)
        d = self.data
        contact = self._contact_force if self._paper_contact else self.contact_forces()
        kernel.readout(d.qpos, d.qvel, d.qfrc_passive, d.ten_length, d.xpos, self._usea_qfrc, self._joint_qfrc,
                       contact, self._cmd_mode, self._cmd_values, self.motor_energy, *self._readout_args, out)
        return out

    def _readout_layout_args(self) -> tuple[np.ndarray, np.ndarray]:
        """:func:`kernel.readout`'s index and constant arrays: counts, bodies and dofs; per structure
        the b-SEAs (row, motor and joint qpos) and the cables (row, MuJoCo tendon, winding motor
        qpos or -1 for a passive one; rest length and stiffness)."""
        idx, cfg, paths = self.index, self.config, self._paths
        usea_row = {n: i for i, n in enumerate(idx.usea_names)}
        hip, hip_motor, hip_joint, cable, tendon, winding, rest, stiffness = ([] for _ in range(8))
        for i, name in enumerate(idx.structure_names):
            side, kind = name.split("_", 1)
            if kind == "gl_ilio":
                hip.append(i)
                hip_motor.append(idx.motor_qpos[idx.motor_index(f"{side}_hip_motor")])
                hip_joint.append(idx.joint_qpos[idx.joint_names.index(f"{side}_hip")])
                continue
            cable.append(i)
            tendon.append(idx.structure_tendon[i])
            winding.append(self._usea_motor_qpos[usea_row[name]] if name in usea_row else -1)
            rest.append(paths[kind].rest_length)
            stiffness.append(paths[kind].stiffness)
        ints = np.concatenate([[len(idx.joint_names), len(idx.motor_names), len(hip), len(cable), idx.trunk_body,
                                -1 if idx.base_dof is None else idx.base_dof],
                               idx.joint_qpos, idx.joint_dof, idx.motor_qpos, idx.motor_dof, hip, hip_motor, hip_joint,
                               cable, tendon, winding]).astype(np.int64)
        floats = np.concatenate([[cfg.motor.supply_voltage, self.motor.back_emf_constant,
                                  cfg.motor.armature_resistance, self.motor.torque_per_amp,
                                  cfg.structures.gl_ilio.stiffness, self._spool], rest, stiffness]).astype(np.float64)
        return ints, floats

    def contact_forces(self) -> np.ndarray:
        """Ground reaction force on each contact point (heel, toe per foot), (4, 3) world [N]."""
        if self._paper_contact:
            return self._contact_force.copy()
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

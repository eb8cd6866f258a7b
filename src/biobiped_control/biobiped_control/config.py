"""Controller parameters (``controller.*`` in the ``controller_node`` section of the params file)."""

from __future__ import annotations

import dataclasses

from biobiped_model.params import param
from biobiped_model.trajectory import DEMAND_MULTIPLE


@dataclasses.dataclass(frozen=True)
class JointLimits:
    low_deg: float = param(unit="deg", low=-180.0, high=180.0)
    high_deg: float = param(unit="deg", low=-180.0, high=180.0)


@dataclasses.dataclass(frozen=True)
class Limits:
    """Safety limits; leaving them sends the safe command (every drive at 0 V)."""

    hip: JointLimits = param(JointLimits(low_deg=-40.0, high_deg=80.0))        # estimate: mechanical range
    knee: JointLimits = param(JointLimits(low_deg=-130.0, high_deg=5.0))       # estimate
    ankle: JointLimits = param(JointLimits(low_deg=-50.0, high_deg=50.0))      # estimate
    voltage: float = param(24.0, unit="V", low=0.0, high=200.0, doc="|u| on every command")
    current: float = param(20.0, unit="A", low=0.0, high=500.0,
                           doc="|i| predicted from the measured speed, on every command")
    plan_current_multiple: float = param(DEMAND_MULTIPLE, low=1.0, high=1e6,
                                         doc="a plan whose feedforward current exceeds this x the current limit "
                                             "anywhere is refused (biobiped_model.trajectory.DEMAND_MULTIPLE)")


@dataclasses.dataclass(frozen=True)
class ControllerConfig:
    mode: str = param("feedforward_pd", choices=("feedforward_pd", "pd", "feedforward"),
                      doc="feedforward + PD (paper), PD only (high gain / excitation), feedforward only")
    output: str = param("impedance", choices=("impedance", "voltage"),
                        doc="impedance: the drive runs the PD at its rate; voltage: raw volts from here")
    rate: float = param(1000.0, unit="Hz", low=1.0, high=100000.0)
    trigger: str = param("state", choices=("state", "timer"),
                         doc="state: one command per new state (lockstep-safe); timer: at the rate on the ROS clock")
    loop: str = param("compiled", choices=("python", "compiled"),
                      doc="the per-period path: python (rclpy) or compiled (biobiped_rt's C loop; trigger state)")
    pd_gain_scale: float = param(1.0, low=0.0, high=1000.0, doc="multiplies the gains in pd mode (high gain)")
    stale_periods: int = param(5, low=1, high=100000, doc="no fresh state for this many periods: safe command")
    trajectory_file: str = param("", doc="load this .npz at configure instead of waiting for /biobiped/trajectory")
    limits: Limits = param(Limits())

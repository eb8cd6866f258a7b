"""Planning parameters (``planning.*`` in the ``planning_node`` section of the params file)."""

from __future__ import annotations

import dataclasses
import math

from biobiped_model.params import param


@dataclasses.dataclass(frozen=True)
class JointPD:
    kp: float = param(unit="N m/rad", low=0.0, high=1e5)
    kd: float = param(unit="N m s/rad", low=0.0, high=1e4)


@dataclasses.dataclass(frozen=True)
class Step1:
    """Step 1 on the rigid model: the joints prescribed (``prescribed``: hybrid dynamics, the slide
    and the contact forces from the rigid dynamics) or driven by a low-gain joint PD (``pd``, the
    paper's first option; the gains below)."""

    method: str = param("prescribed", choices=("prescribed", "pd"),
                        doc="prescribed: joints on q_d exactly, the rest from the dynamics; pd: low-gain joint PD")
    hip: JointPD = param(JointPD(kp=200.0, kd=4.0))
    knee: JointPD = param(JointPD(kp=200.0, kd=4.0))
    ankle: JointPD = param(JointPD(kp=100.0, kd=2.0))
    keyframe: str = param("q_flex", choices=("q_flex", "q_ex"), doc="initial state of the rollout")


@dataclasses.dataclass(frozen=True)
class Filtering:
    """Zero-phase (forward-backward Butterworth) low-pass filters of Step 2."""

    order: int = param(2, low=1, high=8, doc="per pass; forward-backward doubles it")
    angles: str = param("data", choices=("data", "none"),
                        doc="Step 1's input, a recording's joint angles: data = per joint the cutoff its own noise "
                            "floor gives (biobiped_planning.filtering.noise_cutoffs; none for exact samples); none")
    input_cutoff: float = param(0.0, unit="Hz", low=0.0, high=1e4,
                                doc="on q_hat and tau_hat before the inverse; 0 = no filter")
    output_cutoff: float = param(150.0, unit="Hz", low=0.0, high=1e4,
                                 doc="on theta_d before it is differentiated; 0 = no filter")
    drive_fit: bool = param(True, doc="lower a motor's output cutoff rung by rung (x 1/sqrt(2), at most "
                                      "steps.DRIVE_FIT_RUNGS - 1 times) to the highest at which its plan is within "
                                      "the drive's current limit and the supply; a motor beyond them at every rung "
                                      "keeps output_cutoff")


@dataclasses.dataclass(frozen=True)
class Excitation:
    """The paper's open-loop sinusoidal motor excitation (§4)."""

    frequency: float = param(2.0, unit="Hz", low=0.01, high=50.0, doc="f0")
    cycles: int = param(10, low=1, high=100000)
    phase_deg: float = param(141.6, unit="deg", low=-360.0, high=360.0,
                             doc="phi of y = A sin(w t + phi) + B; -90 starts at rest in q_flex's motor positions")

    @property
    def phase(self) -> float:
        """phi [rad]."""
        return math.radians(self.phase_deg)


@dataclasses.dataclass(frozen=True)
class Learning:
    """Learning from trials (:mod:`biobiped_planning.learning`): after each model-based run the
    plan's tau_m,d takes up the PD's measured effort, low-passed."""

    trials: int = param(5, low=1, high=100, doc="model-based runs in all, the first on the plan as planned")
    gain: float = param(1.0, low=0.0, high=2.0, doc="share of the PD's effort taken up per trial")
    cutoff: float = param(20.0, unit="Hz", low=0.1, high=1e4,
                          doc="zero-phase low-pass of the update (the filter Q of the learning law)")


@dataclasses.dataclass(frozen=True)
class PlanningConfig:
    step1: Step1 = param(Step1())
    filtering: Filtering = param(Filtering())
    excitation: Excitation = param(Excitation())
    learning: Learning = param(Learning())
    slack_tension: float = param(10.0, unit="N", low=0.0, high=1e3,
                                 doc="a u-SEA asked for less tension is slack: its motor angle is bridged smoothly")
    on_violation: str = param("clamp", choices=("clamp", "fail"),
                              doc="a u-SEA that would push, or a voltage beyond the supply: clamp and report, or fail")

"""What would make an infeasible plan feasible, each change checked by planning again with it.

Per cause of :mod:`biobiped_planning.feasibility`:
- a stance foot slides: the reference made contact-consistent (:func:`biobiped_planning.designed.hold_feet`);
- a u-SEA would have to push: the joint needs a torque its cable cannot give, so an antagonist
  that would carry it — a stiffer passive one (PL at the knee, TA at the ankle), or a biarticular
  structure attached (BF or GAS at the knee, GAS at the ankle);
- the supply or the current limit: the motion slower (its time stretched).
A sliding cause is mended first (the other spans are usually its consequence); the other changes
are tried on the consistent version when the feet slide. Each change is planned again (Steps 1-2
on the planner's model) and reported with its verdict, so a suggestion is never a guess.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import numpy as np

from biobiped_model import params
from biobiped_model.config import PlantConfig
from biobiped_model.geometry import LegGeometry
from biobiped_planning import designed, feasibility
from biobiped_planning.config import PlanningConfig
from biobiped_planning.reference import JointReference

#: Stiffness factor of a stiffer antagonist, and how much slower a slower motion is.
STIFFER = 2.0
SLOWER = 1.5
#: Per joint kind, the structures that would carry a torque its u-SEA cannot (a flexion torque).
ANTAGONISTS = {"knee": ("pl", "bf", "gas"), "ankle": ("ta", "gas")}


@dataclasses.dataclass(frozen=True)
class Remedy:
    cause: str                       # the feasibility kind it answers: slide, push, voltage, current
    change: str                      # in words
    feasible: bool                   # the plan with the change
    verdict: str                     # one line: what the plan with the change asks
    reference: JointReference | None = None      # the changed reference (slide, slower), where it changes
    overrides: tuple[str, ...] = ()  # the model change (KEY=VALUE), where it changes the model
    plan: object = None              # MotorTrajectory with the change
    report: feasibility.Feasibility | None = None

    def text(self) -> str:
        return f"  - {self.change}: {'FEASIBLE' if self.feasible else 'still not feasible'} — {self.verdict}"


def plan_with_slides(reference: JointReference, plant_config: PlantConfig, planning: PlanningConfig):
    """Steps 1-2 and the feasibility report with the feet's sliding as Step 1 finds it: (rigid,
    plan, report). A reference with its own torques (a recording's, a designed hop's model run)
    gets Step 2 alone, and its feet's slipping is its own physics, not a limit of the plan."""
    from biobiped_planning.steps import run_step1, step2  # noqa: PLC0415

    if reference.torque is not None:        # the motion's own torques: whatever its feet did is its physics
        rigid = reference
        plan = step2(rigid, plant_config, planning)
        return rigid, plan, feasibility.report(plan, plant_config)
    rigid = run_step1(reference, plant_config, planning)
    plan = step2(rigid, plant_config, planning)
    slides = designed.sliding(rigid, LegGeometry.from_config(plant_config), reference.period) \
        if "contact" in rigid.extra else ()
    return rigid, plan, feasibility.report(plan, plant_config, slides)


def held(reference: JointReference, plant_config: PlantConfig, planning: PlanningConfig) -> JointReference:
    """The contact-consistent version of a joint reference (:func:`biobiped_planning.designed.hold_feet`)
    from its Step 1 (what ``biobiped plan --hold-feet`` and ``biobiped execute --hold-feet`` plan)."""
    from biobiped_planning.steps import run_step1  # noqa: PLC0415

    if reference.torque is not None:
        raise ValueError(f"{reference.source}: has its own torques (Step 2 alone): there are no feet to hold")
    return designed.hold_feet(reference, run_step1(reference, plant_config, planning),
                              LegGeometry.from_config(plant_config))


def verdict(plan, report: feasibility.Feasibility) -> str:
    peak = np.abs(plan.feedforward_current).max(axis=0)[:3]
    worst = max(report.infeasible_time.items(), key=lambda kv: kv[1], default=None)
    text = "peak |i| " + " / ".join(f"{v:.1f}" for v in peak) + " A (left hip / knee / ankle)"
    if worst is not None:
        text += f"; {len(report.spans)} span(s), the most {worst[0]} {1e3 * worst[1]:.0f} ms"
    return text


def slower(reference: JointReference, factor: float) -> JointReference:
    """The reference ``factor`` times slower (its smooth form stretched in time), sampled as before."""
    if reference.smooth is None:
        raise ValueError("only a reference with a smooth form (keyframes, a designed motion) can be stretched")
    stretched = _Stretched(reference.smooth, factor)
    dt = reference.sample_period
    t = np.arange(int(np.floor(reference.duration * factor / dt + 1e-9)) + 1) * dt
    return JointReference(t, stretched(t), None, f"{reference.source}, {factor:g}x slower", stretched,
                          period=None if reference.period is None else round(reference.period * factor, 9))


class _Stretched:
    """q(t / factor) and its derivatives (picklable)."""

    def __init__(self, form, factor: float):
        self.form, self.factor = form, factor

    def __call__(self, at, nu=0):
        return self.form(np.asarray(at, float) / self.factor, nu) / self.factor ** nu


def candidates(report: feasibility.Feasibility, plant_config: PlantConfig) -> list[tuple[str, str, tuple[str, ...], float]]:
    """The changes to try for a report's causes other than sliding: (cause, change, overrides, slower factor)."""
    kinds = {v.kind for v in report.spans}
    out = []
    pushing = sorted({v.name.split("_", 1)[1] for v in report.spans if v.kind == "push"})
    for joint in pushing:
        for name in ANTAGONISTS.get(joint, ()):
            spec = plant_config.structure(name)
            if spec.enabled:
                k = spec.stiffness * STIFFER
                out.append(("push", f"{name.upper()} {STIFFER:g}x stiffer ({k / 1e3:.1f} kN/m)",
                            (f"structures.{name}.stiffness={k!r}",), 1.0))
            else:
                out.append(("push", f"{name.upper()} attached ({spec.stiffness / 1e3:.1f} kN/m)",
                            (f"structures.{name}.enabled=true",), 1.0))
    if kinds & {"voltage", "current"}:
        out.append((sorted(kinds & {"voltage", "current"})[0], f"the motion {SLOWER:g}x slower", (), SLOWER))
    return out


def remedies(reference: JointReference, report: feasibility.Feasibility, plant_config: PlantConfig,
             planning: PlanningConfig, rigid: JointReference | None = None,
             progress: Callable[[str], None] = lambda text: None) -> list[Remedy]:
    """The changes that answer the report's causes, each planned again (a periodic reference: one
    period of it, on its periodic orbit), with their verdicts; the feasible first."""
    if report.feasible:
        return []
    geometry = LegGeometry.from_config(plant_config)
    base = reference
    out: list[Remedy] = []
    if any(v.kind == "slide" for v in report.spans):
        if rigid is None:
            raise ValueError("the sliding remedy needs Step 1's result (rigid)")
        progress("planning the consistent version (the stance feet held)")
        held = designed.hold_feet(reference, rigid, geometry)
        _, plan, held_report = plan_with_slides(held, plant_config, planning)
        out.append(Remedy("slide", "hold the stance feet (the contact-consistent version: "
                          f"joints moved by {designed.deviation_text(reference, held)})",
                          held_report.feasible, verdict(plan, held_report), held, (), plan, held_report))
        if held_report.feasible:
            return out
        base, report = held, held_report
    one = base.until(base.period) if base.period is not None else base
    for cause, change, overrides, factor in candidates(report, plant_config):
        progress(f"planning with {change}")
        config = params.override(plant_config, overrides, "remedy:") if overrides else plant_config
        changed = slower(one, factor) if factor != 1.0 else one
        _, plan, changed_report = plan_with_slides(changed, config, planning)
        suffix = " (on the consistent version)" if base is not reference else ""
        out.append(Remedy(cause, change + suffix, changed_report.feasible, verdict(plan, changed_report),
                          changed if factor != 1.0 else None, overrides, plan, changed_report))
    return sorted(out, key=lambda r: not r.feasible)


def text(found: list[Remedy]) -> str:
    if not found:
        return ""
    return "\n".join(["what would make it feasible (each planned again with the change):", *(r.text() for r in found)])

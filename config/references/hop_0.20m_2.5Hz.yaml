# A designed hop: 0.20 m (the hip's highest minus lowest per cycle) at 2.5 Hz, the feet on the
# ground for 30 % of each cycle, 10 cycles. The planner looks for it on its model
# (biobiped_planning.hop_design): `biobiped plan config/references/hop_0.20m_2.5Hz.yaml`, or
# `biobiped execute ... --identify` to run it on the robot (docs/planning-guide.md, "Plan a new motion").
designed:
  hop:
    height_m: 0.20
    frequency_hz: 2.5
    duty: 0.30
    cycles: 10

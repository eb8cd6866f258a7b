# A designed hop: 0.24 m at 2 Hz, the feet on the ground for 30 % of each cycle, 10 cycles
# (biobiped_planning.hop_design; docs/planning-guide.md, "Plan a new motion").
designed:
  hop:
    height_m: 0.24
    frequency_hz: 2.0
    duty: 0.30
    cycles: 10

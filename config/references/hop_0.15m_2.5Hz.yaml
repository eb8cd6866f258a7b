# A designed hop: 0.15 m at 2.5 Hz, the feet on the ground for 32 % of each cycle, 10 cycles — near
# what the paper's excitation itself makes the robot do at 2.5 Hz (biobiped_planning.hop_design;
# docs/planning-guide.md, "Plan a new motion").
designed:
  hop:
    height_m: 0.15
    frequency_hz: 2.5
    duty: 0.32
    cycles: 10

# A designed reference: a slow squat, both legs alike (hip, knee, ankle in degrees, the stack's
# joint convention: q_flex = [26, -63, 13], q_ex = [13, -26, -13]), a periodic cubic spline through
# the keyframes, 2 s per squat, 3 squats; the feet stay on the ground.
# `biobiped plan config/references/squat.yaml` plans it (docs/planning-guide.md, "Plan a new motion").
keyframes:
  periodic: true
  repeat: 3
  times:        [0.0, 1.0, 2.0]
  postures_deg: [[26.0, -63.0, 13.0],
                 [18.0, -40.0, -2.0],
                 [26.0, -63.0, 13.0]]

# A designed reference: keyframes of both legs alike (hip, knee, ankle in degrees, the stack's joint
# convention: q_flex = [26, -63, 13], q_ex = [13, -26, -13]), through which a periodic cubic spline
# passes: from crouched, a quick extension and back, at 2 Hz, 10 cycles.
# `biobiped plan config/references/squat_hop.yaml` plans it (docs/planning-guide.md, "Plan a new motion").
keyframes:
  periodic: true
  repeat: 10
  times:        [0.0, 0.20, 0.30, 0.40, 0.50]
  postures_deg: [[26.0, -63.0, 13.0],
                 [22.0, -50.0, 5.0],
                 [13.0, -26.0, -13.0],
                 [20.0, -45.0, 0.0],
                 [26.0, -63.0, 13.0]]

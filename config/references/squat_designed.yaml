# A designed squat: what the designer names — the hip's rise above its height in q_flex at given
# times, both feet on the ground — and the planner makes the rest consistent with the contacts:
# each foot held where it stands in q_flex (on its toe, as the robot stands), its pitch kept, the
# joint angles from the leg's inverse kinematics (biobiped_planning.designed.stance_motion).
# 2 s per squat, 3 squats. `biobiped plan config/references/squat_designed.yaml` plans it,
# `biobiped execute config/references/squat_designed.yaml` runs it on the robot (docs/planning-guide.md).
designed:
  stance:
    posture: q_flex
    times:  [0.0, 1.0, 2.0]
    rise_m: [0.0, 0.06, 0.0]
    periodic: true
    repeat: 3

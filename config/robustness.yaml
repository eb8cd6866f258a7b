# Monte Carlo over robots that differ from the model, for `biobiped robustness`
# (biobiped_bringup/robustness.py). The model (planner, controller) stays nominal; each sample's
# robot has the config's unmodelled physics and, with `sensors: robot`, its encoders.
robustness:
  samples: 200
  seed: 1
  sensors: robot
  vary:
    robot.trunk.mass: {relative: 0.10}
    robot.thigh.mass: {relative: 0.10}
    robot.shank.mass: {relative: 0.10}
    robot.foot.mass: {relative: 0.10}
    structures.gl_ilio.stiffness: {relative: 0.10}
    structures.vas.stiffness: {relative: 0.10}
    structures.pl.stiffness: {relative: 0.10}
    structures.sol.stiffness: {relative: 0.10}
    structures.ta.stiffness: {relative: 0.10}
    motor.armature_resistance: {relative: 0.20}
    contact.stiffness: {factor: [0.5, 2.0]}

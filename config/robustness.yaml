# Monte Carlo over robots that differ from the model, for `biobiped robustness`
# (biobiped_design/robustness.py). The model (planner, controller) stays nominal; each sample's
# robot has the config's unmodelled physics, drawn around their estimates, and, with
# `sensors: robot`, its encoders. Each plan route runs on the sample's open loop; a hop is kept when
# every evaluated cycle flies at least half as long as the nominal robot's open loop.
robustness:
  samples: 200
  seed: 1
  robot: hardware        # the named robot (config/robots.yaml) the samples are drawn around
  sensors: robot
  routes: [paper, positions, replay]
  vary:
    # masses and stiffnesses: manufacturing and assembly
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
    # the losses the planner does not know: each +-50 % of its estimate
    unmodelled.joint_damping: {relative: 0.5}
    unmodelled.cable_damping: {relative: 0.5}
    unmodelled.bsea_damping: {relative: 0.5}
    unmodelled.gearbox_friction: {relative: 0.5}
    unmodelled.gearbox_efficiency: {relative: 0.2143}   # the loss 1 - 0.7 +-50 %: efficiency 0.55-0.85
    unmodelled.cable_guide_friction: {relative: 0.5}
    unmodelled.hip_friction: {relative: 0.5}
    unmodelled.hip_damping: {relative: 0.5}
    drive.inductance: {relative: 0.5}
    drive.current_limit: {relative: 0.3333}            # 10-20 A: amplifiers of this class
    # the geometry: +-5 %
    robot.thigh.length: {relative: 0.05}
    robot.shank.length: {relative: 0.05}
    robot.foot.length: {relative: 0.05}
    robot.foot.heel_distance: {relative: 0.05}
    robot.foot.ankle_height: {relative: 0.05}
    robot.trunk.com_height: {relative: 0.05}
    motor.spool_radius: {relative: 0.05}

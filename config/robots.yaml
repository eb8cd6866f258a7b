# The named robots of --robot NAME (biobiped hop, learn, identify, execute; config/robustness.yaml's
# robot:): each is the params file's robot (config/biobiped1.yaml, section /**) with these settings on
# the simulated robot only. The planner's and controller's model is the params file's in every case:
# the robot differs from it by what only the robot has (unmodelled, drive; sensors with --sensors).
robots:
  # today's default: every loss the robot's datasheets give (the gearheads' efficiency, friction and
  # play, the cables' guide friction and damping, the joints', b-SEA's and hip transmission's
  # friction and damping), the winding's inductance and the amplifier's 15 A current limit
  hardware: {}
  # what the paper says its forward model has and its inverse neglects: "damping is incorporated in
  # the dynamics equations of the motor, transmission and joint for the forward dynamics simulation",
  # and "the computation of the hip transmission torque does not consider any friction" (§3-4). So
  # the joints', cables', b-SEA's and hip transmission's damping and the hip transmission's friction,
  # at the params file's values; none of what the paper does not name: the gearheads are ideal
  # (efficiency 1, no Coulomb friction, no play), the guides frictionless, the motor's electrics
  # quasi-static (no inductance) and the current unlimited (its motor model has none)
  paper:
    unmodelled.gearbox_efficiency: 1.0
    unmodelled.gearbox_friction: 0.0
    unmodelled.gearbox_backlash_deg: 0.0
    unmodelled.cable_guide_friction: 0.0
    drive.inductance: 0.0
    drive.limit_current: false
  # the robot is the model itself: no unmodelled physics, no current limit, no inductance
  # (biobiped_model.config.IDEAL_ROBOT, which PlantConfig.ideal() applies; tests/test_config.py
  # checks that the two agree)
  ideal:
    unmodelled.joint_damping: 0.0
    unmodelled.cable_damping: 0.0
    unmodelled.cable_guide_friction: 0.0
    unmodelled.cable_wrap_deg: 0.0
    unmodelled.bsea_damping: 0.0
    unmodelled.gearbox_friction: 0.0
    unmodelled.gearbox_backlash_deg: 0.0
    unmodelled.gearbox_efficiency: 1.0
    unmodelled.hip_friction: 0.0
    unmodelled.hip_damping: 0.0
    drive.limit_current: false
    drive.inductance: 0.0

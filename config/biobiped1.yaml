# BioBiped1 — plant parameters, in ROS 2 params-file form (docs/architecture.md: "Conventions", "The plant model").
# Section /** is shared by every node (sim, planning, control); node sections add their own keys.
# Units are SI (angles in rad) unless a key ends in _deg. Values marked "# fact" are the paper's
# Table 1; "# estimate" values are not published anywhere we could read: each says its basis.
# Override any key from the CLI with --set KEY=VALUE (dotted, e.g. structures.vas.stiffness=12.0e3).
#
# Calibration: the estimates marked "calibrated" were fitted, within the ranges written beside
# them, so that the paper's open-loop excitation at 2 Hz hops as the paper reports its robot's open
# loop does (duty factor 25.57 %, hopping height 0.26 m: highest minus lowest hip height per cycle)
# — nothing of the model-based run in the objective (scripts/calibrate.py cost(), tested). With the
# first estimates (flat-footed stance, 150 N m/rad hip, 10 (i+1) mm levers, 4.4 kg trunk) the robot
# only bobbed (duty factor 1.0, 0.094 m): a flat foot slaps down at every landing and loses ~40 % of
# the hop's energy. Standing on the forefoot, a shorter foot, stiffer levers and the knee/ankle
# motors' mass on the thigh make a stable period-1 hop, and the excitation's phase
# (planning_node: phase_deg) launches it from standing. The values are the best point, rounded, of
# `scripts/calibrate.py search --iterations 80 --seed 31` from the previous calibration's point and
# `search --iterations 80 --seed 37` from its best, with the robot's datasheet-grade losses on
# (section unmodelled, drive); `make hop` and tests/test_calibration.py measure the result.
/**:
  ros__parameters:
    robot:
      trunk:
        mass: 6.0            # kg        estimate, calibrated (4.0-6.0): 10 kg robot minus the legs; hip motors ride here
        com_height: 0.15     # m         estimate: trunk CoM above the hip axis
        hip_width: 0.18      # m         estimate: lateral hip distance (no effect in the planar model)
      thigh:
        mass: 1.5714         # kg        estimate, calibrated: knee and ankle motors with gearboxes (~0.9 kg each) ride on it
        length: 0.32         # m         estimate: 1.1 m tall; q_ex puts the ankle under the hip only with equal segments
        com_fraction: 0.45   # -         estimate: CoM 45 % down from the hip
      shank:
        mass: 0.2143         # kg        estimate, calibrated (shank 12-45 % of thigh + shank): tube, bearings, cable guides only
        length: 0.32         # m         estimate: equal to the thigh (see above)
        com_fraction: 0.45   # -         estimate
      foot:
        mass: 0.2143         # kg        estimate, calibrated: 0.3 kg scaled with the legs' share of the mass
        length: 0.1482       # m         estimate, calibrated (0.13-0.17): heel to toe
        ankle_height: 0.06   # m         estimate: ankle axis above the sole
        heel_distance: 0.0482 # m        estimate, calibrated (0.03-0.06): heel behind the ankle, along the sole
        sole_pitch_at_zero_deg: 12.51  # deg estimate, calibrated (12-20): the paper's postures have q_H+q_K+q_A =
                                      # -24 deg (q_flex) and -26 deg (q_ex); 12.5 stands the robot on its
                                      # forefoot, heel 11.5 deg up in q_flex, 13.5 deg in q_ex (24 would be flat)
    motor:                   # geared DC motor, the same in hip, knee and ankle
      torque_constant: 2.6e-2      # N m/A     fact (k_t)
      speed_constant: 2.6e-2       # V s/rad   fact (k_v, rotor side)
      armature_resistance: 0.611   # Ohm       fact (R_a)
      rotor_inertia: 3.3e-6        # kg m^2    fact (I_r)
      gear_ratio: 66.0             # -         fact (n_g)
      gearbox_inertia: 7.0e-8      # kg m^2    fact (I_g)
      viscous_damping: 1.5e-4      # N m s/rad fact (d_vg, rotor and gearbox)
      supply_voltage: 24.0         # V         estimate: back-EMF at hopping speeds plus the IR drop
      spool_radius: 0.015          # m         estimate: r_M; ~350 N continuous cable force
    structures:
      gl_ilio:                     # hip b-SEA: tau = k_e (theta_H - q_H)
        stiffness: 185.1           # N m/rad   estimate, calibrated (80-300; first estimate 150)
      vas:                         # knee u-SEA, extensor
        stiffness: 15.5e+3          # N/m       fact (15.5 N/mm)
        attachment: 4              # -         fact
        rest_angle_deg: -70.0      # deg       fact
        guide_point: [0.0532, 0.15]  # m       estimate, calibrated (x 0.03-0.07): cable guide on the thigh, anterior, above the knee
        lever_angle_deg: 26.68     # deg       estimate, calibrated (20-75): lever direction on the shank
        enabled: true
      pl:                          # knee passive flexor
        stiffness: 6.7e+3           # N/m       fact
        attachment: 1              # -         fact
        rest_angle_deg: -70.0      # deg       fact
        guide_point: [-0.04, 0.15] # m         estimate: posterior thigh
        lever_angle_deg: 225.0     # deg       estimate: posterior, perpendicular at mid-range
        enabled: true
      sol:                         # ankle u-SEA, plantar flexor
        stiffness: 13.3e+3          # N/m       fact
        attachment: 4              # -         fact
        rest_angle_deg: 15.0       # deg       fact
        guide_point: [-0.04, 0.15] # m         estimate: posterior shank, above the ankle
        lever_angle_deg: 180.0     # deg       estimate: heel lever, straight back
        enabled: true
      ta:                          # ankle passive dorsiflexor
        stiffness: 4.1e+3           # N/m       fact
        attachment: 1              # -         fact
        rest_angle_deg: 15.0       # deg       fact
        guide_point: [0.04, 0.15]  # m         estimate: anterior shank
        lever_angle_deg: 0.0       # deg       estimate: forward on the foot
        enabled: true
      rf:                          # biarticular hip flexor / knee extensor (off: not in the paper's Table 1)
        stiffness: 6.7e+3           # N/m       estimate: same order as PL
        attachment: 4              # -         estimate
        rest_angles_deg: [13.0, -26.0]  # deg  estimate: taut from q_ex on
        guide_point: [0.05, 0.05]  # m         estimate: anterior pelvis
        lever_angle_deg: 45.0      # deg       estimate: as VAS
        enabled: false
      bf:                          # biarticular hip extensor / knee flexor
        stiffness: 6.7e+3           # N/m       estimate
        attachment: 2              # -         estimate
        rest_angles_deg: [13.0, -26.0]  # deg  estimate
        guide_point: [-0.05, 0.0]  # m         estimate: posterior pelvis
        lever_angle_deg: 225.0     # deg       estimate: as PL
        enabled: false
      gas:                         # biarticular knee flexor / ankle plantar flexor
        stiffness: 10.0e+3          # N/m       estimate
        attachment: 3              # -         estimate
        rest_angles_deg: [-26.0, 13.0]  # deg  estimate
        guide_point: [-0.03, 0.05] # m         estimate: posterior thigh above the knee
        lever_angle_deg: 180.0     # deg       estimate: heel lever, as SOL
        enabled: false
      attachment_levers: [0.025, 0.0375, 0.05, 0.0625]  # m  estimate, calibrated (x 0.8-1.25 of 10 (i + 1) mm): attachment i -> 12.5 (i + 1) mm
    contact:                       # per contact point (heel, toe of each foot); paper Table 1, Ref. 14
      model: paper                 # 'paper' (the law below) or 'mujoco' (MuJoCo's own soft contact)
      stiffness: 8.0e+3             # N/m       fact (k_c)
      damping: 1.0e+4               # N s/m^2   fact (lambda_c)
      mu_kinetic: 0.6              # -         fact (mu_fk)
      stiction_velocity: 1.0e-3    # m/s       fact (v_stic)
      mu_static: 0.8               # -         fact (mu_fs)
      tangential_stiffness: 1.0e+4  # N/m       fact (k_fs)
      tangential_damping: 40.0     # N s/m     fact (d_fs)
    gains:                         # motor PD gains, volts per rad of output-side motor angle
      hip: {kp: 200.0, kd: 50.0}   # fact
      knee: {kp: 30.0, kd: 8.0}    # fact
      ankle: {kp: 30.0, kd: 4.0}   # fact
    simulation:
      physics_step: 1.25e-4        # s   8 physics steps per 1 kHz control period. Halving it changes a 1 s drop
                                   #     onto the forefeet by 1.7 mrad at the impact (4.2 mrad from 2.5e-4), and
                                   #     the study's duty factor and hop height not in the 3rd digit
      control_period: 1.0e-3       # s   must be an integer multiple of physics_step
      integrator: implicitfast     # the drive's -kd*theta_dot and back-EMF are integrated implicitly
      gravity: 9.81                # m/s^2
      base: slide                  # 'slide': trunk on the rig's vertical guide; 'fixed': hung in the air
      base_height: 1.0             # m   hip height when base is fixed
    postures:                      # paper §4
      q_flex: {hip_deg: 26.0, knee_deg: -63.0, ankle_deg: 13.0}
      q_ex: {hip_deg: 13.0, knee_deg: -26.0, ankle_deg: -13.0}
    # The robot's physics that the planner's inverse neglects (paper §3: damping is in the forward
    # simulation only; the hip transmission torque has no friction). Only the simulated robot
    # applies these (sim_node's robot.* section, or biobiped hop --plant-set); --ideal zeroes them.
    # Values set from their physical basis before any run with them.
    unmodelled:
      joint_damping: 0.02          # N m s/rad estimate: sealed ball bearings of 10-20 mm shafts drag ~1e-2 N m at ~1 rad/s
      cable_damping: 5.0           # N s/m     estimate: 2 zeta sqrt(k m), zeta 0.02 (steel spring + cable), k 15.5 N/mm, m 1 kg;
                                   #           every cable (u-SEAs and PL, TA), while taut only
      cable_guide_friction: 0.12   # -         estimate: mu of a steel cable over a smooth metal or polymer guide (0.1-0.15)
      cable_wrap_deg: 75.0         # deg       estimate: a u-SEA cable's wrap over its guide (60-90 deg): exp(mu phi) = 1.17,
                                   #           the joint's side carries 17 % more (less) than the spring while it pulls (yields)
      cable_slide_velocity: 0.02   # m/s       estimate (numerical): the guide friction changes direction over +-2 cm/s of sliding
                                   #           (tanh); a knee at 3 rad/s slides the VAS over its guide at 6 cm/s
      bsea_damping: 0.2            # N m s/rad estimate: 2 zeta sqrt(k I), zeta 0.02, k 224 N m/rad, I 0.15 kg m^2 (leg about the hip)
      gearbox_friction: 0.2        # N m       estimate: Coulomb, output side, at no load: ~0.1 A no-load current x k_t n_g = 0.17 N m,
                                   #           rounded up for the gearhead seals
      gearbox_backlash_deg: 1.0    # deg       estimate: a three-stage planetary gearhead's play at the output, about 1 deg
                                   #           (250x the motor encoder's step); the motor encoder reads the rotor's side
      gearbox_output_inertia: 5.0e-5  # kg m^2 estimate: what turns on the output side of the play (last stage's carrier
                                   #           and planets, output shaft, spool)
      gearbox_efficiency: 0.7      # -         estimate: a three-stage planetary gearhead of this class under load (maxon GP 32 C,
                                   #           66:1: 70 % max.): a Coulomb friction of 0.3 |tau_m| on top of the no-load friction
      hip_friction: 0.1            # N m       estimate: Coulomb of the hip transmission's bearings and coupling, on top of its gearbox
      hip_damping: 0.05            # N m s/rad estimate: viscous part of the same
    identified:                    # the losses the planner's model knows (Step 2's inverse); all 0: the paper's
                                   # inverse, which neglects them. biobiped identify measures them on the robot
                                   # and writes the values to give with --model-set (the robot ignores this section)
      cable_wrap_friction: 0.0     # rad       mu phi of a u-SEA cable's guide
      cable_slide_velocity: 0.02   # m/s       numerical, as the robot's unmodelled.cable_slide_velocity
      gearbox_backlash_deg: 0.0    # deg       the gearheads' play
      bsea_damping: 0.0            # N m s/rad across the hip b-SEA's spring
      gearbox_friction: 0.0        # N m       the gearheads' Coulomb friction at no load, output side
      hip_friction: 0.0            # N m       the hip transmission's, on top of its gearhead's
      gearbox_load_friction: 0.0   # -         Coulomb friction per N m of motor torque (1 - the gearheads' efficiency)
      hip_damping: 0.0             # N m s/rad the hip transmission's viscous friction
      gearbox_slide_velocity: 0.05 # rad/s     numerical: over +-this the feedforward's friction goes from holding the
                                   #           load at rest (the least current that does) to sliding (1/200 of the
                                   #           motors' 10 rad/s peaks)
    drive:                         # the motor drive's current loop, at the physics rate (the supply clamps u)
      limit_current: true
      current_limit: 15.0          # A         estimate: peak current of a 24 V servo amplifier for a motor of this class
                                   #           (maxon ESCON 50/5: 5 A continuous, 15 A peak)
      inductance: 1.2e-4           # H         estimate: terminal inductance of a 24 V, 0.6 Ohm graphite-brush motor of
                                   #           this class (maxon RE 35: 0.119 mH), L/R = 0.2 ms; the current is solved
                                   #           exactly over each physics step (8 kHz) and the current loop clamps it
                                   #           there (a real amplifier's loop runs at 25-50 kHz: the same clamp, sooner)
    sensors:                       # what the encoders deliver (0: exact); biobiped hop --sensors robot sets the robot's
      joint_counts: 0              # counts/rev, 0: exact
      motor_counts: 0              # counts/rev of the gearbox output, 0: exact
      joint_noise_deg: 0.0         # deg, white noise std
      motor_noise_deg: 0.0         # deg, white noise std
      latency: 0.0                 # s, a whole number of control periods
      seed: 0

# The simulation node's own parameters (ros2 run biobiped_sim sim_node --ros-args --params-file config/biobiped1.yaml).
sim_node:
  ros__parameters:
    sim:
      mode: lockstep               # lockstep | realtime | free
      watchdog_timeout: 0.02       # s   realtime: an older command trips the drives to 0 V
      initial_keyframe: q_flex     # q_flex | q_ex
      diagnostics_period: 0.1      # s of sim time
      lockstep_republish: 0.2      # s of wall time: republish the waiting state (late subscribers)
      start_paused: false

# The planning node (ros2 run biobiped_planning planning_node --ros-args --params-file config/biobiped1.yaml).
planning_node:
  ros__parameters:
    reference:
      source: excitation           # excitation | sinusoid | csv | keyframes | bag | positions | mean_cycle | file
      path: ""                     # the csv, keyframes .yaml, bag or .npz for those sources
      output: ""                   # save the plan here (.npz); empty: do not
    planning:
      slack_tension: 10.0          # N   a u-SEA asked for less counts as slack: Step 2 bridges its motor angle
                                   #     smoothly (in flight the cable snaps between 0 and ~80 N; see steps.py).
                                   #     10 N puts the bridge ends next to each snap (see input_cutoff)
      on_violation: clamp          # clamp (and report) | fail
      step1:                       # Step 1 on the rigid model
        method: prescribed         # prescribed (joints on q_d exactly, slide and contact from the dynamics) | pd
                                   # (the paper's first option: low-gain joint PD with the gains below; estimates)
        hip: {kp: 200.0, kd: 4.0}       # N m/rad, N m s/rad (tracking within 6 deg of a 2 Hz flex-ex sinusoid)
        knee: {kp: 200.0, kd: 4.0}
        ankle: {kp: 100.0, kd: 2.0}
        keyframe: q_flex
      filtering:                   # zero-phase Butterworth (forward-backward), per pass
        order: 2
        angles: data               # Step 1's input (a recording's joint angles, the positions route): data = per joint
                                   #     the cutoff where the samples' spectrum falls to twice its white noise floor
                                   #     (an encoder's grid and noise; filtering.noise_cutoffs), none for exact
                                   #     samples; none = never filter
        input_cutoff: 0.0          # Hz  on q_hat and tau_hat; 0 = none. A bag of the simulator is noise-free: there
                                   #     a filter only smears each cable snap (at 300 Hz, with a 20 N slack
                                   #     threshold, the model-based run drew 0.9 % more energy than the open loop;
                                   #     at 25 Hz it lost the hop); set one (e.g. 100 Hz) for encoder data
        output_cutoff: 150.0       # Hz  on theta_d before differentiating (it is differentiated twice); 0 = none
        drive_fit: true            #     per motor, the output cutoff lowered rung by rung (x 1/sqrt 2, down to 13 Hz)
                                   #     to the highest at which its plan is within the drive's current limit
                                   #     (drive.current_limit) and the supply: "irrelevant peaks" (paper §4) are
                                   #     those the drive cannot give; a motor beyond them at every rung keeps 150 Hz
      excitation:
        frequency: 2.0             # Hz  f0 (paper §4)
        cycles: 10
        phase_deg: 141.6           # deg phi of y = A sin(w t + phi) + B; -90 would start at rest in q_flex's
                                   #     motor angles, where the robot only bobs; 145.9 opens with a step towards
                                   #     q_ex that launches the first hop (calibrated with the plant)
      learning:                    # learning from trials (biobiped learn; biobiped_planning/learning.py)
        trials: 5                  #     model-based runs in all, the first on the plan as planned
        gain: 1.0                  #     share of the PD's effort taken up per trial: 1 takes all of it (the
                                   #     feedforward the PD made up for, for a repeatable motion)
        cutoff: 20.0               # Hz  zero-phase low-pass Q of the update: the hop's first ten harmonics at
                                   #     2 Hz; above them the touch-downs' transients, which differ from trial
                                   #     to trial, and encoder quantization (not repeatable: not learnable)

# The controller (ros2 run biobiped_control controller_node --ros-args --params-file config/biobiped1.yaml).
# It also reads the /** section: the motor model and the PD gains (gains.*) come from there.
controller_node:
  ros__parameters:
    use_sim_time: true             # false on the robot
    controller:
      mode: feedforward_pd         # feedforward_pd (paper) | pd (high gain; the excitation baseline) | feedforward
      output: impedance            # impedance (the drive runs the PD) | voltage (raw volts; stability-checked)
      rate: 1000.0                 # Hz
      trigger: state               # state: one command per new state (lockstep) | timer: at the rate
      loop: compiled               # the per-period path: python (rclpy) | compiled (biobiped_rt's C loop on rcl; trigger state)
      pd_gain_scale: 1.0           # pd mode: gains x this
      stale_periods: 5             # no fresh state for this many periods: safe command
      trajectory_file: ""          # a saved plan (.npz) instead of /biobiped/trajectory
      limits:                      # estimates of the mechanical range
        hip: {low_deg: -40.0, high_deg: 80.0}
        knee: {low_deg: -130.0, high_deg: 5.0}
        ankle: {low_deg: -50.0, high_deg: 50.0}
        voltage: 24.0              # V
        current: 20.0              # A
        plan_current_multiple: 100.0  # a plan asking more than this x the current limit anywhere is refused (two
                                   #     orders of magnitude: only noise differentiated four times, or a wrong unit)

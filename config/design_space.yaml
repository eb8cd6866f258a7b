# The design space of `biobiped optimize` (biobiped_design/space.py): what may change, what is
# minimized, what a feasible design must hold (no u-SEA push, the supply, the drive's current
# limit, the rotor speed). Ranges: about 0.5x to 2x each nominal stiffness (config/biobiped1.yaml),
# the attachments the robot's levers offer (1-4), the biarticular structures attached or not, a motor
# and a gearbox of the catalogue (config/motors.yaml: only the paper's motor and 66:1 are real parts),
# and the drive's current limit: the servo amplifier is chosen with the motor (15 A: the config's estimate
# of a 24 V amplifier for this motor; 20-30 A: the next sizes, below the motor's 39 A stall current 24 V / R_a).
objectives: [electrical_energy_J]     # one: CMA-ES; several, e.g. [electrical_energy_J, peak_current_ratio]: NSGA-II
speed_limit_rpm: 9000                 # the paper's motor (config/motors.yaml: an estimate)
parameters:
  structures.gl_ilio.stiffness: {low: 90.0, high: 370.0, log: true}
  structures.vas.stiffness: {low: 7.75e3, high: 31.0e3, log: true}
  structures.sol.stiffness: {low: 6.65e3, high: 26.6e3, log: true}
  structures.pl.stiffness: {low: 3.35e3, high: 13.4e3, log: true}
  structures.ta.stiffness: {low: 2.05e3, high: 8.2e3, log: true}
  structures.vas.attachment: {low: 1, high: 4}
  structures.sol.attachment: {low: 1, high: 4}
  structures.rf.enabled: {choices: [false, true]}
  structures.rf.stiffness: {low: 1.0e3, high: 20.0e3, log: true}
  structures.bf.enabled: {choices: [false, true]}
  structures.bf.stiffness: {low: 1.0e3, high: 20.0e3, log: true}
  structures.gas.enabled: {choices: [false, true]}
  structures.gas.stiffness: {low: 1.0e3, high: 30.0e3, log: true}
  catalogue.motor: {choices: [paper, illustrative-larger, illustrative-smaller, illustrative-fast]}
  catalogue.gearbox: {choices: [43.0, 53.0, 66.0, 86.0, 111.0]}
  drive.current_limit: {choices: [15.0, 20.0, 25.0, 30.0]}

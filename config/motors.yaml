# Motor-gearbox catalogue for `biobiped dimension` (biobiped_bringup/dimensioning.py).
# Per motor: k_t [N m/A], k_v [V s/rad] (rotor side), R_a [Ohm], I_r [kg m^2] (rotor),
# nominal_voltage [V], continuous_current [A] (thermal: what it carries indefinitely),
# max_speed [rpm] (rotor), and a source. Gearboxes: ratio, inertia I_g [kg m^2] (rotor side),
# viscous damping d_vg [N m s/rad] (rotor and gearbox, rotor side), source.
# Only the paper's motor and gearbox are from the paper (Table 1); their continuous current and
# maximum speed are not in it and are estimates, stated below. Every other entry is ILLUSTRATIVE:
# made up by scaling the paper's motor as a larger or smaller motor of the same family would scale
# (k_t and k_v together, R_a against them), not a product's data sheet.
motors:
  - name: paper
    source: "paper Table 1 (k_t, k_v, R_a, I_r); continuous current and maximum speed estimated"
    k_t: 2.6e-2
    k_v: 2.6e-2
    R_a: 0.611
    I_r: 3.3e-6
    nominal_voltage: 24.0
    continuous_current: 3.6     # estimate: ~8 W of copper loss (R_a i^2) continuously, what a ~40 mm brushed motor sheds
    max_speed: 9000.0           # estimate: the usual limit of a small graphite-brushed motor of this class
  - name: illustrative-larger
    source: "illustrative: the paper's motor scaled up (k_t x1.4, R_a x0.6, I_r x2, more thermal capacity)"
    k_t: 3.64e-2
    k_v: 3.64e-2
    R_a: 0.367
    I_r: 6.6e-6
    nominal_voltage: 24.0
    continuous_current: 5.5
    max_speed: 8000.0
  - name: illustrative-smaller
    source: "illustrative: the paper's motor scaled down (k_t x0.7, R_a x1.8, I_r x0.5)"
    k_t: 1.82e-2
    k_v: 1.82e-2
    R_a: 1.10
    I_r: 1.65e-6
    nominal_voltage: 24.0
    continuous_current: 2.4
    max_speed: 12000.0
  - name: illustrative-fast
    source: "illustrative: a low-k_t winding of the paper's motor (k_t x0.6, R_a x0.36, same size)"
    k_t: 1.56e-2
    k_v: 1.56e-2
    R_a: 0.22
    I_r: 3.3e-6
    nominal_voltage: 24.0
    continuous_current: 6.0
    max_speed: 12000.0
gearboxes:
  - {ratio: 66.0, inertia: 7.0e-8, damping: 1.5e-4, source: "paper Table 1"}
  - {ratio: 43.0, inertia: 7.0e-8, damping: 1.5e-4, source: "illustrative: another stage combination, the paper's inertia and damping"}
  - {ratio: 53.0, inertia: 7.0e-8, damping: 1.5e-4, source: "illustrative"}
  - {ratio: 86.0, inertia: 7.0e-8, damping: 1.5e-4, source: "illustrative"}
  - {ratio: 111.0, inertia: 7.0e-8, damping: 1.5e-4, source: "illustrative"}

# Configuration 1 (POCVs): the Table 6.1 plant family with an automatic design
# (compare the published C1/F1): integrator + 2 zeros + 2 poles searched for
# the least high-frequency gain, then an automatic prefilter.
# Tracking bounds: eqs. 6.16-6.17 with their names swapped (as printed,
# |T_U| < |T_L| at every frequency: see docs/qft.md).
description: Table 6.1 family, automatic controller and prefilter (compare C1/F1), sampled at 1 kHz.
circuit:
  configuration: 1
qft:
  family:
    kind: intervals
    numerator: [[0.11748, 0.41138], [0.0014723, 1.2564]]
    denominator: [1, [3.56, 14.39], [0.3638, 47.45]]
  specs:
    robust_stability: {max: 1.6}
    tracking:
      upper: {num: [1], den: [0.0333333333333, 0.365, 1]}
      lower: {gain: 1, poles_rad_s: [15, 3, 4, 5, 60, 20000]}
      band_rad_s: [0.37, 7.5]
  controller: {mode: auto, integrators: 1, real_zeros: 2, real_poles: 2}
  prefilter: {mode: auto, real_zeros: 1, real_poles: 2}
  discretise: {sample_time_s: 0.001, method: tustin}

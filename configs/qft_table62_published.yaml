# Configuration 2 (CBVs): the Table 6.2 plant family with the published
# controller C2 (eq. 6.70) and prefilter F2 (eq. 6.71): analysis only.
# Tracking bounds: eqs. 6.68-6.69 with their names swapped (as printed,
# |T_U| < |T_L| at every frequency: see docs/qft.md).
description: Table 6.2 family, published C2/F2, analysed on the whole family and sampled at 1 kHz.
circuit:
  configuration: 2
qft:
  family:
    kind: intervals
    numerator: [[0.010828, 0.137649], [0.070368, 0.873781]]
    denominator: [1, [3.73427, 8.48604], [2.46266, 32.9731]]
  specs:
    robust_stability: {max: 1.6}
    tracking:
      upper: {num: [1], den: [0.0333333333333, 0.365, 1]}
      lower: {gain: 1, poles_rad_s: [15, 3, 4, 5, 60, 20000]}
      band_rad_s: [0.37, 7.5]
  controller: {mode: given, gain: 50528, zeros_rad_s: [23.66, 8.6], poles_rad_s: [1944, 44.72]}
  prefilter: {mode: given, form: roots, gain: 0.047594, zeros_rad_s: [44.66, 47.82], poles_rad_s: [7.495, 13.56]}
  discretise: {sample_time_s: 0.001, method: tustin}

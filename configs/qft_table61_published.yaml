# Configuration 1 (POCVs): the Table 6.1 plant family with the published
# controller C1 (eq. 6.18) and prefilter F1 (eq. 6.19): analysis only.
# Tracking bounds: eqs. 6.16-6.17 with their names swapped (as printed,
# |T_U| < |T_L| at every frequency: see docs/qft.md).
description: Table 6.1 family, published C1/F1, analysed on the whole family and sampled at 1 kHz.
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
  controller: {mode: given, gain: 530467, zeros_rad_s: [19, 2.967], poles_rad_s: [414, 0.0828]}
  prefilter: {mode: given, form: roots, gain: 0.032019, zeros_rad_s: [128, 51.87], poles_rad_s: [5.324, 39.93]}
  discretise: {sample_time_s: 0.001, method: tustin}

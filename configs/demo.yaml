# The whole chain on configuration 2 at 245 kg in a few minutes (make demo):
# optimize -> identify -> qft-design -> closed-loop, artefacts in runs/demo/.
# Budgets are cut down from the thesis's for speed: a 2-parameter MNM with
# 40 evaluations, a 2-case identification grid fitted with a first-order
# model (our pump-lag plant is first order in the band: docs/identify.md),
# an automatic QFT design, and the closed loop at two loads.
name: demo
description: Configuration 2, the whole design chain with small budgets.
circuit:
  configuration: 2
load:
  attached_mass_kg: 245
signal:
  kind: multistep
optimize:
  parameters:
    cbv_a.pilot_ratio: [0.5, 10]
    cbv_b.pilot_ratio: [0.5, 10]
  max_evals: 40
identify:
  loads_kg: [0, 245]
  amplitudes_v: [2.68]
  asymmetric: null
  numerator_order: 0
  denominator_order: 1
  band_rad_s: [0.37, 18]
qft:
  # The pipeline replaces this with its own runs/demo/identify.h5.
  family_from: ../runs/demo/identify.h5
  specs:
    robust_stability: {max: 1.6}
    # Rejecting disturbances up to 3 rad/s gives the loop its bandwidth; the
    # tracking spec alone lets the search buy a cheap, slow loop.
    sensitivity: {max: 0.3, frequency_max_rad_s: 3}
    tracking:
      upper: {num: [1], den: [0.0333333333333, 0.365, 1]}
      lower: {gain: 1, poles_rad_s: [15, 3, 4, 5, 60, 20000]}
      band_rad_s: [0.37, 7.5]
  controller: {mode: auto, integrators: 1, real_zeros: 2, real_poles: 2}
  prefilter: {mode: auto, real_zeros: 1, real_poles: 2}
  discretise: {sample_time_s: 0.001, method: tustin}
closed_loop:
  # No controller here: the pipeline passes its runs/demo/qft.h5.
  loads_kg: [0, 245]
  references_m_s: [0.03, -0.03]

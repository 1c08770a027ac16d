# The whole chain on configuration 2 at 245 kg in a few minutes (make demo):
# optimize -> identify -> qft-design -> closed-loop, artefacts in runs/demo/.
# Budgets are cut down from the thesis's for speed: a 2-parameter MNM with
# 40 evaluations, a 2-case identification grid fitted with the thesis's
# TF2 (b1 s + b0)/(s^2 + a1 s + a0) over 0.37-7.5 rad/s,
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
  numerator_order: 1
  denominator_order: 2
  band_rad_s: [0.37, 7.5]
qft:
  # The pipeline replaces this with its own runs/demo/identify.h5.
  family_from: ../runs/demo/identify.h5
  specs:
    robust_stability: {max: 1.6}
    # Rejecting disturbances up to 3 rad/s gives the loop its bandwidth; the
    # tracking spec alone lets the search buy a cheap, slow loop.
    sensitivity: {max: 0.3, frequency_max_rad_s: 3}
    # The calibrated plants have a slow pole-zero pair below the band (leakage against the
    # arm's load): without this the step creeps the last 2-3 % for seconds.
    output_disturbance: {max: 0.05, frequency_max_rad_s: 0.2}
    tracking:
      upper: {num: [1], den: [0.0333333333333, 0.365, 1]}
      lower: {gain: 1, poles_rad_s: [15, 3, 4, 5, 60, 20000]}
      band_rad_s: [0.37, 7.5]
  design_frequencies_rad_s: [0.05, 0.1, 0.2, 0.37, 0.75, 1.5, 3, 5, 7.5]
  # No corner more than a decade below the lowest design frequency: no bound sees one there, and
  # the search once parked the PI zero at 1e-3 rad/s, which leaves a 2 % error for ~1000 s.
  controller: {mode: auto, integrators: 1, real_zeros: 2, real_poles: 2, corner_range_rad_s: [0.005, 1.0e+5]}
  prefilter: {mode: auto, real_zeros: 2, real_poles: 3}
  discretise: {sample_time_s: 0.001, method: tustin}
closed_loop:
  # No controller here: the pipeline passes its runs/demo/qft.h5.
  loads_kg: [0, 245]
  references_m_s: [0.03, -0.03]

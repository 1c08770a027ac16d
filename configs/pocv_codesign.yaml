# Co-design against the sequential thesis chain on configuration 1 (issue 18):
# `hydrosize codesign configs/pocv_codesign.yaml`. The co-design designs a QFT controller
# and prefilter per direction on the circuit linearised at 0.03 m/s, sizes the ten valve
# parameters of Table 5.1 for the scheduled closed loop, and designs again on the sized
# valves; the sequential chain sizes for open-loop RMS jerk, identifies the chirp grid and
# designs one controller. Both run on the verify grid below, scored point by point by the
# closed-loop objective (the envelope violation, % of the step).
name: pocv_codesign
description: Configuration 1, co-designed valves and scheduled controllers against the sequential chain.
circuit:
  configuration: 1
load:
  attached_mass_kg: 245
signal:
  kind: multistep
optimize:
  # No `parameters`: Table 5.1's ten for configuration 1.
  method: mnm
  max_evals: 200
  loads:
    - {attached_mass_kg: 0}
    - {attached_mass_kg: 245}
identify:
  loads_kg: [0, 245]
  amplitudes_v: [2.68]
  asymmetric: null
  numerator_order: 1
  denominator_order: 2
  band_rad_s: [0.37, 7.5]
qft:
  # Each chain passes its own identify.h5: this is only where `hydrosize qft-design` alone looks.
  family_from: ../runs/pocv_codesign/identify.h5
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
  # the search once parked the sequential chain's PI zero at 1e-3 rad/s (a 2 % error for ~1000 s).
  controller: {mode: auto, integrators: 1, real_zeros: 2, real_poles: 2, corner_range_rad_s: [0.005, 1.0e+5]}
  prefilter: {mode: auto, real_zeros: 2, real_poles: 3}
  discretise: {sample_time_s: 0.001, method: tustin}
closed_loop:
  # No controller: each chain designs its own.
  loads_kg: [0, 245]
  references_m_s: [0.03, -0.03]
verify:
  loads_kg: [0, 122, 245, 368]
  speeds_m_s: [0.015, 0.03, 0.045]
codesign:
  mean_speed_m_s: 0.03
  rounds: 1

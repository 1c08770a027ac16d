# Configuration 1 (pilot-operated check valves) at 245 kg through the whole chain
# (make pipeline CASE=configs/pocv_pipeline.yaml, about a minute):
# - optimize: the POCV pilot ratios by MNM, 60 evaluations;
# - identify: the thesis grid (0/122/245/368 kg x 1.18/2.68/4.18 V and the
#   asymmetric chirp) on the optimised circuit, fitted with the thesis's TF1/TF2
#   (b1 s + b0)/(s^2 + a1 s + a0) over 0.37-7.5 rad/s;
# - qft-design: an automatic design for that family, with the thesis's robust
#   stability and tracking specs and a sensitivity bound that gives the loop
#   its bandwidth;
# - closed-loop: the design at 1 kHz over the thesis's loads and +/-0.03,
#   +/-0.045 m/s steps (section 6.3).
name: pocv_pipeline
description: Configuration 1 through optimize, identify, qft-design and closed-loop.
circuit:
  configuration: 1
load:
  attached_mass_kg: 245
signal:
  kind: multistep
optimize:
  parameters:
    pocv_a.pilot_ratio: [1, 5]
    pocv_b.pilot_ratio: [1, 5]
  max_evals: 60
identify:
  numerator_order: 1
  denominator_order: 2
  band_rad_s: [0.37, 7.5]
qft:
  # The pipeline replaces this with its own runs/pocv_pipeline/identify.h5.
  family_from: ../runs/pocv_pipeline/identify.h5
  specs:
    robust_stability: {max: 1.6}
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
  # the search once parked the PI zero at 1e-3 rad/s, which leaves a 3 % error for ~1000 s.
  controller: {mode: auto, integrators: 1, real_zeros: 2, real_poles: 2, corner_range_rad_s: [0.005, 1.0e+5]}
  prefilter: {mode: auto, real_zeros: 2, real_poles: 3}
  discretise: {sample_time_s: 0.001, method: tustin}
closed_loop:
  # No controller: the pipeline passes its qft.h5.
  references_m_s: [0.03, -0.03, 0.045, -0.045]
  duration_s: 6

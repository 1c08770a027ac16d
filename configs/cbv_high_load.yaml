# Configuration 2, 245 kg attached, thesis baseline valve settings
# (section 5.4: screws at 2 and 1.5 turns, pilot ratios 1), multistep
# polynomial command.
# `hydrosize optimize` runs the 4-parameter search of section 5.4.2: both
# CBVs' pilot ratios in [0.5, 10] and screw turns in [0, 5] (Table 5.1).
description: The counterbalance-valve circuit (configuration 2) with 245 kg attached, before optimisation.
circuit:
  configuration: 2
load:
  attached_mass_kg: 245
signal:
  kind: multistep
optimize:
  # No `parameters`: Table 5.1's four for configuration 2.
  method: mnm
identify:
  # `hydrosize identify`: the thesis grid (section 6.2.1): 0/122/245/368 kg x
  # 1.18/2.68/4.18 V symmetric chirps plus one +2.68/-2.28 V asymmetric chirp
  # at this case's load (245 kg), 70 s each (eqs. 6.10-6.11), fitted by TF1/TF2
  # (b1 s + b0)/(s^2 + a1 s + a0) over 0.37-7.5 rad/s where coherence >= 0.6.
  loads_kg: [0, 122, 245, 368]
  amplitudes_v: [1.18, 2.68, 4.18]
  asymmetric: {amplitude_v: 2.68, negative_amplitude_v: 2.28}
  band_rad_s: [0.37, 7.5]
  coherence_min: 0.6
  numerator_order: 1
  denominator_order: 2

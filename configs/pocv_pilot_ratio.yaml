# Configuration 1, 245 kg attached: the 2-parameter pilot-ratio search of
# section 5.4.1 (both POCV pilot ratios in [1, 5], baseline 3 and 3).
description: Configuration 1 at 245 kg, POCV pilot ratios sized by MNM.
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
  method: mnm

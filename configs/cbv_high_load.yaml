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

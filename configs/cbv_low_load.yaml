# Configuration 2, 41 kg attached, thesis baseline valve settings
# (section 5.4), multistep polynomial command.
# `hydrosize optimize` runs the 4-parameter search of section 5.4.2. At low
# load the thesis narrows the screw range to [1.5, 5] turns: near zero turns
# the bias force of the single-rod area difference dominates.
description: The counterbalance-valve circuit (configuration 2) with 41 kg attached, before optimisation.
circuit:
  configuration: 2
load:
  attached_mass_kg: 41
signal:
  kind: multistep
optimize:
  parameters:
    cbv_a.pilot_ratio: [0.5, 10]
    cbv_b.pilot_ratio: [0.5, 10]
    cbv_a.screw_turns: [1.5, 5]
    cbv_b.screw_turns: [1.5, 5]
  method: mnm

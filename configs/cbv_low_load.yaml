# Configuration 2, 41 kg attached, thesis baseline valve settings
# (section 5.4), multistep polynomial command.
description: The counterbalance-valve circuit (configuration 2) with 41 kg attached, before optimisation.
circuit:
  configuration: 2
load:
  attached_mass_kg: 41
signal:
  kind: multistep

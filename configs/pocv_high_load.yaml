# Configuration 1, 245 kg attached, thesis baseline valve settings
# (section 5.4), multistep polynomial command.
description: The pilot-operated check valve circuit (configuration 1) with 245 kg attached, before optimisation.
circuit:
  configuration: 1
load:
  attached_mass_kg: 245
signal:
  kind: multistep

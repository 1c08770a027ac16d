# Configuration 1, 41 kg attached, thesis baseline valve settings
# (section 5.4), multistep polynomial command.
# `hydrosize optimize` runs the 10-parameter search of section 5.4.1.
description: The pilot-operated check valve circuit (configuration 1) with 41 kg attached, before optimisation.
circuit:
  configuration: 1
load:
  attached_mass_kg: 41
signal:
  kind: multistep
optimize:
  method: mnm
  mnm:
    max_restarts: 15

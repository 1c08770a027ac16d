# Configuration 1, 245 kg attached, thesis baseline valve settings
# (section 5.4), multistep polynomial command.
# `hydrosize optimize` sizes both POCVs: the 10-parameter search of
# section 5.4.1 over Table 5.1's box (pilot ratio, cracking and full-open
# pressure, maximum area and area gain of each valve).
description: The pilot-operated check valve circuit (configuration 1) with 245 kg attached, before optimisation.
circuit:
  configuration: 1
load:
  attached_mass_kg: 245
signal:
  kind: multistep
optimize:
  # No `parameters`: Table 5.1's ten for configuration 1.
  method: mnm
  mnm:
    max_restarts: 15

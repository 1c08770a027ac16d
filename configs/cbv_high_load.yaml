# Configuration 2 (counterbalance valves), 245 kg attached, thesis baseline
# valve settings (section 5.4), multistep polynomial command.
description: Counterbalance-valve circuit at high load (245 kg), before optimisation.
circuit:
  configuration: 2
load:
  attached_mass_kg: 245
signal:
  kind: multistep

# Configuration 1 (pilot-operated check valves) under the thesis's
# published QFT controller C1 (eq. 6.18) and prefilter F1 (eq. 6.19),
# sampled at 1 kHz, over the reference steps and loads of section 6.3.
description: Configuration 1 with the published C1/F1 in closed loop.
circuit:
  configuration: 1
closed_loop:
  controller: {gain: 530467, zeros_rad_s: [19, 2.967], poles_rad_s: [414, 0.0828], form: time_constant}
  prefilter: {gain: 0.032019, zeros_rad_s: [128, 51.87], poles_rad_s: [5.324, 39.93], form: roots}
  sample_rate_hz: 1000
verify:
  # `hydrosize verify`: the loads and speeds of section 6.3 (Fig. 6.22), both
  # directions, each run against the T_L/T_U envelope (eqs. 6.16-6.17).
  loads_kg: [0, 41, 122, 245, 368]
  speeds_m_s: [0.03, 0.045]

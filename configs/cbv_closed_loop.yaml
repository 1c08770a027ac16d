# Configuration 2 (counterbalance valves) under the thesis's published QFT
# controller C2 (eq. 6.70) and prefilter F2 (eq. 6.71), sampled at 1 kHz:
# the reference steps of section 6.6 (+/-0.03 and +/-0.045 m/s) at loads
# 0-368 kg. C2's high-frequency gain is 147 dB; docs/closed-loop.md shows
# what a 1 kHz implementation does with it.
description: Configuration 2 with the published C2/F2 in closed loop.
circuit:
  configuration: 2
closed_loop:
  controller: {gain: 50528, zeros_rad_s: [23.66, 8.6], poles_rad_s: [1944, 44.72], form: time_constant}
  prefilter: {gain: 0.047594, zeros_rad_s: [44.66, 47.82], poles_rad_s: [7.495, 13.56], form: roots}
  sample_rate_hz: 1000
verify:
  # `hydrosize verify`: the grid of Figs. 6.45/6.46, both directions, each run
  # against the T_L/T_U envelope (eqs. 6.16-6.17). On the calibrated model C2 saturates in
  # a ~20 Hz limit cycle at every point (issue 27), so this exits 1.
  loads_kg: [0, 41, 122, 245, 368]
  speeds_m_s: [0.03, 0.045]

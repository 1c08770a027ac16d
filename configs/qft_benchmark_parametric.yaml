# The classic QFT benchmark (a parametric family coefficient intervals cannot write):
# P(s) = k a/(s(s + a)), k and a in [1, 10]; |T| <= 1.2 at every frequency; tracking over
# 0.1-10 rad/s between T_L = 120/(s^3 + 17 s^2 + 82 s + 120) and
# T_U = 0.6584 (s + 30)/(s^2 + 4 s + 19.752). One zero, two poles; the plant is type 1, so
# the default adds no integrator. The published global optimum is 130.8 dB of
# high-frequency gain, the literature's measure: so this benchmark searches for it
# (cost: high_frequency_gain) rather than for the noise-band gain.
description: parametric QFT benchmark k a/(s(s+a)), automatic design
qft:
  family:
    kind: parametric
    parameters: {k: [1, 10], a: [1, 10]}
    numerator: ["k*a"]
    denominator: [1, "a", 0]
  specs:
    robust_stability: {max: 1.2}
    tracking:
      lower: {num: [120], den: [1, 17, 82, 120]}
      upper: {num: [0.6584, 19.752], den: [1, 4, 19.752]}
      band_rad_s: [0.1, 10]
  controller: {mode: auto, real_zeros: 1, real_poles: 2, cost: high_frequency_gain}

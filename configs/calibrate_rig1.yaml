# A calibration a new user can run: `make calibrate-demo` writes the records
# (python -m hydrosize.calibrate.demo: a synthetic configuration 1 rig, the
# default parameter set with four values changed, sensor noise on x, v, p_A,
# p_B) into runs/calibrate_demo/, then runs `hydrosize calibrate` on this case.
# The fit starts from the default set and should find the rig's values
# (hydrosize/calibrate/demo.py's HIDDEN) and pass its verdict on the model.
description: Configuration 1's unknown parameters from three rig records (docs/calibrate.md).
circuit:
  configuration: 1
calibrate:
  parameters:
    pump.time_constant_s: [0.01, 1.0]
    pump.leakage_m3_s_per_pa: [1.0e-13, 1.0e-10]
    friction.viscous_n_s_per_m: [100, 30000]
    fluid.bulk_modulus_pa: [2.0e+8, 3.0e+9]
  records:
    - path: ../runs/calibrate_demo/rig1_chirp_0kg.csv
      load_kg: 0
      initial_position_m: 0.0
      channels: {x: {noise: 5.0e-5}, v: {noise: 2.0e-3}, p_A: {noise: 2.0e+4}, p_B: {noise: 2.0e+4}}
    - path: ../runs/calibrate_demo/rig1_chirp_245kg.csv
      load_kg: 245
      initial_position_m: 0.0
      channels: {x: {noise: 5.0e-5}, v: {noise: 2.0e-3}, p_A: {noise: 2.0e+4}, p_B: {noise: 2.0e+4}}
    - path: ../runs/calibrate_demo/rig1_multistep_245kg.csv
      load_kg: 245
      initial_position_m: 0.0
      channels: {x: {noise: 5.0e-5}, v: {noise: 2.0e-3}, p_A: {noise: 2.0e+4}, p_B: {noise: 2.0e+4}}

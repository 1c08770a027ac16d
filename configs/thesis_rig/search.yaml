# The stated search that calibrated the default parameter set thesis_rig_2026
# (hydrosize/specs/parameter_sets.py) against the thesis's own evidence.
# Rerun: `make thesis-rig` (python -m hydrosize.thesis_rig): it runs the stages
# below from the first guesses and says whether it lands on the shipped set.
#
# Each stage walks its grid in the order written (outer parameter first, each
# from the first guess outwards: the best-known parameter outermost, so it
# moves last) and takes the first point whose finding passes (the least bad
# when none does); later stages hold it. The stages are coupled (the line
# volumes change the identified family), so the sequence runs twice; the
# second sweep chooses what the first did.
#
# The evidence is findings and published ranges, not rig records: Tables
# 6.1/6.2 print the range of each identified coefficient over the 12 runs,
# not the runs, so there is nothing for `hydrosize calibrate` to fit; the
# identified families are matched by rerunning the thesis's identification
# on the model (finding identified_families).
start: first_guess_2025
sweeps: 2
stages:
  - name: line volumes and pump leakage
    # Section 5.4.2: configuration 2's baseline is near optimal, so it must not
    # limit-cycle retracting at 245 kg (at most 15 oscillations, Fig. 5.13).
    # The leakage is the better known (a 42-series pump's volumetric efficiency),
    # the hose volumes the least: walk the volumes at the first-guess leakage first.
    finding: cbv_retraction_cycles
    grid:
      circuit.pump.leakage_m3_s_per_pa: [1.0e-12, 5.0e-12]         # 0.6 and 3 L/min at 100 bar
      circuit.lines.volume_a_m3: [1.3e-4, 2.5e-4, 5.0e-4, 1.0e-3]   # 1, 2, 4, 8 m of 1/2 in hose
    tied:
      circuit.lines.volume_b_m3: circuit.lines.volume_a_m3          # the same hose on both sides
  - name: arm weight in the position load
    # Sections 5.5 and 6.4: configuration 1 vibrates retracting at 0 and 41 kg.
    finding: pocv_low_load_vibration
    grid:
      load.arm_mass_kg: [0.0, 40.0, 80.0]    # Table 4.2 literal, half, the whole M_eq
  - name: pump lag
    # Tables 6.1/6.2: the identified 1/2 families of both configurations.
    finding: identified_families
    grid:
      circuit.pump.time_constant_s: [0.03, 0.1, 0.15, 0.2, 0.25, 0.3, 0.4]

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
  - name: POCV poppet and pilot dynamics
    # Issue 27: second-order POCVs (docs/model.md "Valve dynamics"), both alike, over their physical
    # range: small cartridge poppets ring at 50-300 Hz, a pilot orifice lags by up to tens of
    # milliseconds, seal friction reseats them 0.1-0.6 bar below their 2 bar. They are taken only
    # where they reproduce what they were built for (Figs. 5.6, 5.9, 6.7, 41 kg's jerk below 245 kg's,
    # Table 6.1) and keep the 0 kg vibration; else the valves stay as they stand (static).
    finding: pocv_valve_rows
    adopt: passing
    first: {}
    fixed:
      circuit.pocv_a.dynamics.model: second_order
    grid:
      circuit.pocv_a.dynamics.natural_frequency_hz: [100.0, 50.0, 200.0, 300.0]
      circuit.pocv_a.dynamics.damping_ratio: [0.7, 1.0, 2.0, 0.3]
      circuit.pocv_a.dynamics.pilot_time_constant_s: [0.002, 0.01, 0.03, 0.0]
      circuit.pocv_a.dynamics.hysteresis_pa: [0.0, 3.0e+4]
    tied:
      circuit.pocv_b.dynamics.model: circuit.pocv_a.dynamics.model
      circuit.pocv_b.dynamics.natural_frequency_hz: circuit.pocv_a.dynamics.natural_frequency_hz
      circuit.pocv_b.dynamics.damping_ratio: circuit.pocv_a.dynamics.damping_ratio
      circuit.pocv_b.dynamics.pilot_time_constant_s: circuit.pocv_a.dynamics.pilot_time_constant_s
      circuit.pocv_b.dynamics.hysteresis_pa: circuit.pocv_a.dynamics.hysteresis_pa
  - name: CBV poppet dynamics
    # Issue 27: configuration 2's counterbalance poppets second order, both alike, unlagged (a 2 ms
    # pilot lag limit-cycles the baseline at any damping), with seal friction up to the catalogue's
    # bound (Sun's reseat above 85 % of a standard 1000 psi setting: at most ~1 MPa). Taken only where
    # they bring Table 6.2's 12 fits inside its ranges (each end moved out by a quarter, poles at most
    # 8.5 rad/s) and keep the baseline free of a retraction limit cycle.
    finding: cbv_valve_rows
    adopt: passing
    first: {}
    fixed:
      circuit.cbv_a.dynamics.model: second_order
      circuit.cbv_a.dynamics.pilot_time_constant_s: 0.0
    grid:
      circuit.cbv_a.dynamics.natural_frequency_hz: [100.0, 200.0, 300.0]
      circuit.cbv_a.dynamics.damping_ratio: [0.7, 1.0, 2.0]
      circuit.cbv_a.dynamics.hysteresis_pa: [0.0, 5.0e+5, 1.0e+6]
    tied:
      circuit.cbv_b.dynamics.model: circuit.cbv_a.dynamics.model
      circuit.cbv_b.dynamics.natural_frequency_hz: circuit.cbv_a.dynamics.natural_frequency_hz
      circuit.cbv_b.dynamics.damping_ratio: circuit.cbv_a.dynamics.damping_ratio
      circuit.cbv_b.dynamics.pilot_time_constant_s: circuit.cbv_a.dynamics.pilot_time_constant_s
      circuit.cbv_b.dynamics.hysteresis_pa: circuit.cbv_a.dynamics.hysteresis_pa
  - name: POCV flow forces
    # The jet's closing force on the POCVs' poppets (docs/model.md, "Flow forces"), none in the
    # thesis's laws: a sharp-edged poppet's (69 degrees) over a seat of twice, once and half the
    # valves' 44 mm^2 flow area. Taken only where it reproduces the POCV stage's findings.
    finding: pocv_valve_rows
    adopt: passing
    first: {}
    grid:
      circuit.pocv_a.flow_force.seat_area_m2: [8.8e-5, 4.4e-5, 2.2e-5]
    tied:
      circuit.pocv_b.flow_force.seat_area_m2: circuit.pocv_a.flow_force.seat_area_m2
  - name: CBV flow forces
    # The same on the CBVs' main poppets (38.7 mm^2 of flow area), where the load-holding drop is tens
    # of bar. Taken only where it reproduces the CBV stage's findings.
    finding: cbv_valve_rows
    adopt: passing
    first: {}
    grid:
      circuit.cbv_a.flow_force.seat_area_m2: [7.74e-5, 3.87e-5, 1.94e-5]
    tied:
      circuit.cbv_b.flow_force.seat_area_m2: circuit.cbv_a.flow_force.seat_area_m2

"""Rig records for the shipped calibration examples (``make calibrate-demo``).

A synthetic rig of each circuit: the default parameter set with four values
changed (the "hidden" ones a calibration should find), simulated on the
experiments of ``configs/calibrate_rig1.yaml`` and ``calibrate_rig2.yaml``
(two chirps and a multistep), sampled at 200 Hz with sensor noise, written
as the CSV files those cases read. ``python -m hydrosize.calibrate.demo
[FOLDER]`` writes them (default ``runs/calibrate_demo``).
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

__all__ = ["EXPERIMENTS", "HIDDEN", "NOISE", "main", "write_demo_records"]

#: The values the synthetic rigs have and the default parameter set does not (dotted paths from the root).
HIDDEN = {"circuit.pump.time_constant_s": 0.25, "circuit.pump.leakage_m3_s_per_pa": 3e-12,
          "circuit.friction.viscous_n_s_per_m": 3000.0, "circuit.fluid.bulk_modulus_pa": 0.9e9}
#: Sensor noise of each channel (standard deviation, the channel's unit): a 50 um position
#: sensor, 2 mm/s velocity, 0.2 bar pressure transducers.
NOISE = {"x": 5e-5, "v": 2e-3, "p_A": 2e4, "p_B": 2e4}
_CHIRP = {"kind": "chirp", "amplitude_v": 3.0, "duration_s": 16, "omega_min_rad_s": 1.0, "omega_max_rad_s": 40.0,
          "noise_fraction": 0.0}
#: Each record's file stem, attached mass (kg) and command.
EXPERIMENTS = (("chirp_0kg", 0.0, _CHIRP), ("chirp_245kg", 245.0, _CHIRP), ("multistep_245kg", 245.0, {"kind": "multistep"}))


def write_demo_records(folder, configuration: int, seed: int = 1) -> list:
    """Simulate the synthetic rig of ``configuration`` and write its records; return their paths.

    Parameters
    ----------
    folder : path-like
        Where the CSV files go (``rig<configuration>_<experiment>.csv``); made if missing.
    configuration : {1, 2}
        The circuit.
    seed : int, optional
        Seed of the sensor noise.
    """
    from hydrosize.calibrate.records import write_record_csv
    from hydrosize.simulation import simulate
    from hydrosize.specs import CaseSpec
    from hydrosize.specs.params import set_value

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(seed)
    paths = []
    for stem, mass_kg, signal in EXPERIMENTS:
        data = {"circuit": {"configuration": configuration}, "load": {"attached_mass_kg": mass_kg},
                "signal": signal, "solver": {"output_rate_hz": 200}}
        for path, value in HIDDEN.items():
            set_value(data, path, value)
        run = simulate(CaseSpec.model_validate(data))
        channels = {c: getattr(run, c) + sigma * rng.standard_normal(run.t.size) for c, sigma in NOISE.items()}
        paths.append(write_record_csv(folder / f"rig{configuration}_{stem}.csv", run.t, run.u, channels))
    return paths


def main(argv=None) -> int:
    """``python -m hydrosize.calibrate.demo [FOLDER]``: write both rigs' records.

    Parameters
    ----------
    argv : list of str, optional
        The command's arguments; default ``sys.argv[1:]``.
    """
    argv = sys.argv[1:] if argv is None else argv
    from hydrosize.specs.calibrate import DEMO_FOLDER

    folder = Path(argv[0] if argv else f"runs/{DEMO_FOLDER}")
    for configuration in (1, 2):
        for path in write_demo_records(folder, configuration):
            print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

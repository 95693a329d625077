"""Analyses of flight logs (Sections IV and V of the paper, Fig. 4-10), pure Python: no
rclpy. They read a `cpg_bringup.flightlog.FlightLog` (world NED, body FRD, SI, angles in
rad); only `paper_runs` flies; degrees appear only in `_deg` names and in plot labels.

Modules:
    slow_dynamics  -- Section IV from a flight log to the fits, over:
    wingbeats      -- per-wingbeat extraction (max, min, mean over every beat);
    spectra        -- steady-state and FFT windows before and after a change;
    schedules      -- step and ramp schedules with seeded random lengths;
    second_order   -- the second-order fit of Section IV.
    metrics        -- scalar summaries of a `FlightLog` (roll, yaw rate, altitude gain...).
    figures        -- the paper's figures as PNG files (matplotlib, Agg backend).
    synthetic      -- a synthetic flight log for the analyses' own tests.
    paper_runs     -- the paper's runs (Fig. 4, 8, 9), flown in one process through
                      `loop_config`, the sweeps on `cpg_bringup.sweep`.
    cli            -- `cpg_analysis` (`python -m cpg_bringup.analysis`), the command.
"""

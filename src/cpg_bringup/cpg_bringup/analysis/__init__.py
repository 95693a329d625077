"""The paper's analyses (Sections IV and V, Fig. 4-10), pure Python: no rclpy.

Modules:
    progress       -- a small progress bar on stderr (no dependencies).
    sweep          -- `run_sweep`: parallel, cached, resumable parameter sweeps.
    slow_dynamics  -- per-wingbeat extraction, steady-state/FFT windows, the
                      second-order fit of Section IV, step and ramp schedules.
    metrics        -- scalar summaries of a `FlightLog` (roll, yaw rate, altitude gain...).
    figures        -- the paper's figures as PNG files (matplotlib, Agg backend).

Everything reads a `cpg_bringup.flightlog.FlightLog` (world NED, body FRD, SI,
angles in rad); degrees appear only in `_deg` names and in plot labels.
"""

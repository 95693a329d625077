"""Studies over many flights, each a command with its results in docs/: regions of
attraction (`roa`), torque pulses (`pulses`), the jointed wing (`two_segment`), Floquet
multipliers over operating points (`floquet_cli`), the Monte Carlo robustness study
(`montecarlo`, `robustness`); the parallel ones on the sweep layer (`cpg_bringup.sweep`,
Dask)."""

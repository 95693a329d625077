"""Studies over many flights: the Monte Carlo robustness study (`cpg_montecarlo`) and the
docs page generated from its results (docs/robustness.md)."""

"""Gain searches for the paper's flight (docs/gain_search.md): Floquet designs and scans."""

"""Stability of the periodic flight: periodic orbits, Floquet multipliers, regions of attraction."""

"""Stability of the periodic flight: periodic orbits, Floquet multipliers, regions of
attraction, and the flight's response to torque pulses (`pulses`)."""

"""Outer-loop flight controller (Eq. 18-20, glide PID, yaw damping, flight modes) publishing CPG parameters."""

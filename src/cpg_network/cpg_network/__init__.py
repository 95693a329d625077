"""Coupled Hopf-oscillator central pattern generator (Eq. 1-3) and its ROS 2 node."""

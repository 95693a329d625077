"""Flapping-wing vehicle simulator: blade-element aerodynamics on a 6-DOF rigid body (Eq. 4-17, 21-22), as a hardware-in-the-loop stand-in node.

The core (no rclpy): :mod:`params`, :mod:`frames`, :mod:`kinematics`, :mod:`aero`,
:mod:`rigid_body`, :mod:`simulator`. The node: :mod:`node`.
"""

"""Flapping-wing vehicle simulator (Eq. 4-17, 21-22), a hardware-in-the-loop stand-in node.

Blade-element aerodynamics on a 6-DOF rigid body.

The core (no rclpy): :mod:`params`, :mod:`frames`, :mod:`kinematics`, :mod:`aero`,
:mod:`rigid_body`, :mod:`simulator`. The node: :mod:`node`.
"""

"""Parameter descriptors as the nodes declare them: a description, a range, read-only.

rclpy refuses a value outside a descriptor's range (or of another type) before the node's
own on-set check; `python -m cpg_bringup.contract_table` prints the three nodes'
parameters from these descriptors.
"""
from __future__ import annotations

from typing import Optional

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor


def float_range(text: str, lo: float, hi: float, read_only: bool = False
                ) -> ParameterDescriptor:
    """A floating-point parameter accepted in the closed range [lo, hi] (any step)."""
    return ParameterDescriptor(description=text, read_only=read_only, floating_point_range=[
        FloatingPointRange(from_value=float(lo), to_value=float(hi), step=0.0)])


def int_range(text: str, lo: int, hi: int, read_only: bool = False) -> ParameterDescriptor:
    """An integer parameter accepted in the closed range [lo, hi] (step 1)."""
    return ParameterDescriptor(description=text, read_only=read_only, integer_range=[
        IntegerRange(from_value=int(lo), to_value=int(hi), step=1)])


def described(text: str, read_only: bool = False, ptype: Optional[int] = None
              ) -> ParameterDescriptor:
    """A parameter with a description only (strings, switches, arrays); `ptype` a
    rcl_interfaces ParameterType to fix its type."""
    d = ParameterDescriptor(description=text, read_only=read_only)
    if ptype is not None:
        d.type = ptype
    return d

"""Parameter callbacks that no value can make raise.

rclpy calls a node's on-set callback inside the SetParameters service; an exception
there (a ZeroDivisionError from a denormal rate, an OverflowError from inf) would leave the
executor and end the node. `guard_on_set` turns any exception of the check into a refusal
with its text; `guard_post_set` logs one from applying (the check has accepted the value,
so that is a bug to report, not a reason to exit).
"""
from __future__ import annotations

from rcl_interfaces.msg import SetParametersResult


def guard_on_set(check):
    def guarded(params):
        try:
            return check(params)
        except Exception as exc:  # noqa: BLE001 - a parameter must never end the node
            names = ', '.join(p.name for p in params)
            return SetParametersResult(successful=False, reason=(
                f'{names}: refused, the value could not be checked '
                f'({type(exc).__name__}: {exc})'))
    return guarded


def guard_post_set(node, apply):
    def guarded(params):
        try:
            apply(params)
        except Exception as exc:  # noqa: BLE001
            node.get_logger().error(f'applying {[p.name for p in params]} failed: '
                                    f'{type(exc).__name__}: {exc}')
    return guarded

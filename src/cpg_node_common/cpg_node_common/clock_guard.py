"""A check on `/clock` before rclpy's time source takes it.

Under ``use_sim_time`` rclpy's TimeSource subscribes to ``/clock`` and turns each message
into a ``Time``, which raises on negative seconds ("Seconds value must not be negative")
inside the executor: one such message ended the node. :func:`guard_clock` puts a check in
front of it: a negative stamp, or one jumping forward by more than ``max_jump_s`` from the
last accepted, is refused and counted; a jump back (a restarted simulator) is accepted.

It replaces the TimeSource's callback on the instance and re-creates its subscription, so
it relies on rclpy's TimeSource internals (``_clock_sub``, ``_subscribe_to_clock_topic``),
as of the rclpy version pinned in requirements.txt; a test checks the guard.
"""
from __future__ import annotations

from cpg_node_common.contract import EdgeContract, Refusals, text_rule

MAX_CLOCK_JUMP_S = 3600.0

CLOCK = EdgeContract(
    '/clock (topic) -> every node with use_sim_time', 'rosgraph_msgs/Clock',
    (text_rule('clock.sec', '>= 0', 'ignored (the node clock stays), counted',
               'clock_negative'),
     text_rule('clock', f'at most {MAX_CLOCK_JUMP_S:g} s after the last accepted /clock '
               '(the first: any time >= 0; back: accepted, a restarted simulator)',
               'ignored, counted', 'clock_jump')))


def guard_clock(node, refusals: Refusals, max_jump_s: float = MAX_CLOCK_JUMP_S) -> None:
    """Check every `/clock` message of `node`'s time source (see the module docstring)."""
    ts = node._time_source
    take = type(ts).clock_callback.__get__(ts)
    last = {'ns': None}
    max_jump_ns = int(max_jump_s * 1e9)

    def guarded(msg) -> None:
        sec, nsec = int(msg.clock.sec), int(msg.clock.nanosec)
        if sec < 0:
            refusals.refuse('clock_negative', f'/clock at {sec} s {nsec} ns: negative, ignored')
            return
        ns = sec * 1_000_000_000 + nsec
        if last['ns'] is not None and ns > last['ns'] + max_jump_ns:
            refusals.refuse('clock_jump', f'/clock jumped from {last["ns"] * 1e-9:.6f} s to '
                            f'{ns * 1e-9:.6f} s (more than {max_jump_s:g} s ahead), ignored')
            return
        try:
            take(msg)
        except Exception as exc:  # noqa: BLE001 - nothing arriving may stop the node
            refusals.refuse('clock_invalid', f'/clock refused by rclpy: {exc}')
            return
        last['ns'] = ns

    ts.clock_callback = guarded
    if ts._clock_sub is not None:
        node.destroy_subscription(ts._clock_sub)
        ts._clock_sub = None
        ts._subscribe_to_clock_topic()

"""The controller node's input contract: `odom` (nav_msgs/Odometry) and its settings.

The node checks every odometry message with these bounds (sizes before any value is
read); docs/faults.md's table is generated from the same objects.
"""
from __future__ import annotations

from cpg_node_common.contract import EdgeContract, numeric, text_rule

MAX_MESSAGE_BYTES = 4096    # an Odometry with short frame ids is about 750 bytes
MAX_TEXT = 256
MAX_POSITION_M = 1.0e6
MAX_SPEED_M_S = 1.0e3       # the simulator ends a run beyond 200 m/s
MAX_RATE_RAD_S = 1.0e3      # ... and beyond 500 rad/s
QUATERNION_TOLERANCE = 1e-3
IGNORED = 'ignored (the controller answers the next good odometry), counted'

POSITION = numeric('pose.pose.position', -MAX_POSITION_M, MAX_POSITION_M, 'm', IGNORED,
                   'out_of_range', what='each of x, y, z, finite')
VELOCITY = numeric('twist.twist.linear', -MAX_SPEED_M_S, MAX_SPEED_M_S, 'm/s', IGNORED,
                   'out_of_range', what='each of x, y, z, finite')
RATE = numeric('twist.twist.angular', -MAX_RATE_RAD_S, MAX_RATE_RAD_S, 'rad/s', IGNORED,
               'out_of_range', what='each of x, y, z, finite')

ODOM = EdgeContract(
    'odom (topic) -> flight_controller', 'nav_msgs/Odometry',
    (text_rule('(serialized message)', f'at most {MAX_MESSAGE_BYTES} bytes, checked before '
               'it is deserialized', IGNORED, 'oversized'),
     text_rule('header.frame_id, child_frame_id', f'at most {MAX_TEXT} characters', IGNORED,
               'oversized'),
     POSITION,
     text_rule('pose.pose.orientation', f'finite, unit length within '
               f'{QUATERNION_TOLERANCE:g}', IGNORED, 'out_of_range'),
     VELOCITY, RATE,
     text_rule('header.stamp', 'not before the last tick answered (the same stamp again: '
               'the loop waits, the last set is re-sent); at most max_odom_lead_s (1 s) '
               "ahead of the controller's own time (under use_sim_time the node clock, "
               'else the last tick answered; the first odometry sets it)', IGNORED,
               'stamp_backwards / stamp_ahead')),
    note='A setting changed through SetParameters is checked against every later event of '
         'the scenario: a value a scheduled event would make invalid is refused now, with '
         'the event named. If the controller\'s core fails (an exception, a non-finite '
         'output), its state goes back to the last tick that went well and the last good '
         'set is sent again, stamped at the tick, so the lockstep chain goes on.')

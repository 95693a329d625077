"""The simulator node's input contract: `joint_commands` (sensor_msgs/JointState).

The node checks every command with these bounds (sizes before any value is read); the
docs/faults.md table is generated from the same objects.
"""
from __future__ import annotations

from cpg_node_common.contract import EdgeContract, numeric, text_rule

MAX_MESSAGE_BYTES = 8192     # a command of 8 joints is about 350 bytes
MAX_JOINTS = 8
MAX_TEXT = 256
MAX_JOINT_RATE_RAD_S = 1.0e3  # 10 Hz x 180 deg of stroke is 200 rad/s at its peak
MAX_TRAJECTORY_POINTS = 10000
MAX_TRAJECTORY_S = 1.0       # the longest promise of a set (cpg_parameters period_s)
MAX_TRAJECTORY_BYTES = 4 * 2 ** 20
REFUSED = 'refused whole, the command in force stays'

VELOCITY = numeric('velocity', -MAX_JOINT_RATE_RAD_S, MAX_JOINT_RATE_RAD_S, 'rad/s', REFUSED,
                   'non_finite', what='empty = zero velocity')
POSITION = text_rule('position', 'finite [rad]; beyond the joint limits of vehicle.yaml: '
                     'clamped (a saturating servo), counted as clamped_angles', REFUSED,
                     'non_finite')

JOINT_COMMANDS = EdgeContract(
    'joint_commands (topic) -> flight_sim', 'sensor_msgs/JointState',
    (text_rule('(serialized message)', f'at most {MAX_MESSAGE_BYTES} bytes, checked before '
               'it is deserialized', REFUSED, 'oversized'),
     text_rule('name, position, velocity, effort', f'at most {MAX_JOINTS} entries each, '
               f'names of at most {MAX_TEXT} characters, checked before the values are read',
               REFUSED, 'oversized'),
     text_rule('header.frame_id', f'at most {MAX_TEXT} characters', REFUSED, 'oversized'),
     text_rule('name', "exactly the vehicle's joints (6, or 8 with the two-segment wing), "
               'each once, any order', REFUSED,
               'missing_name / unknown_name / duplicate_name'),
     text_rule('position, velocity', 'one per name (velocity: or none)', REFUSED,
               'length_mismatch'),
     POSITION, VELOCITY,
     text_rule('header.stamp', 'not before the command in force (lockstep: the newest '
               'command stamped at or before the simulated time; realtime: the newest '
               'accepted unless that one was ahead of the node\'s time); at most '
               'max_command_lead_s (1 s) ahead of the node\'s own time: the simulated time, '
               'in realtime pacing whichever of it and the system clock is nearer the stamp '
               '(never of the last command)', REFUSED, 'stamp_backwards / stamp_ahead'),
     text_rule('(publisher)', 'single_writer (on by default in lockstep): only the first '
               'writer matched to joint_commands, while it lives; a second writer is '
               'reported on /diagnostics (second_writer) either way', 'refused whole',
               'other_writer')),
    note='Lockstep keeps the accepted commands in stamp order, so a command ahead of the '
         'others does not lock the ones before it out.')

JOINT_TRAJECTORY = EdgeContract(
    'joint_trajectory (topic, lockstep) -> flight_sim', 'trajectory_msgs/JointTrajectory',
    (text_rule('(serialized message)', f'at most {MAX_TRAJECTORY_BYTES} bytes, checked before '
               'it is deserialized', REFUSED, 'oversized'),
     text_rule('(pacing)', 'lockstep only (hardware gets per-step joint_commands)', REFUSED,
               'trajectory_not_lockstep'),
     text_rule('joint_names, points', f'at most {MAX_JOINTS} joints and '
               f'{MAX_TRAJECTORY_POINTS} points, names of at most {MAX_TEXT} characters, '
               'checked before the points are read', REFUSED, 'oversized'),
     text_rule('joint_names', "exactly the vehicle's joints, each once", REFUSED,
               'missing_name / unknown_name / duplicate_name'),
     text_rule('points[i].positions, .velocities', 'at least 2 points, one value per joint '
               'in each', REFUSED, 'length_mismatch'),
     POSITION, VELOCITY,
     text_rule('points[i].time_from_start', f'0 at the first point, increasing, the last '
               f'within {MAX_TRAJECTORY_S:g} s', REFUSED, 'trajectory_times'),
     text_rule('header.stamp', 'as joint_commands (the stretch starts there)', REFUSED,
               'stamp_backwards / stamp_ahead'),
     text_rule('(publisher)', 'as joint_commands (one writer tracking for both topics)',
               'refused whole', 'other_writer')))

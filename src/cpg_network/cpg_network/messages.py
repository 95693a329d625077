"""cpg_network_node's messages: a CpgParameters message checked and turned into the core's
parameters (:func:`params_from_msg`, the edge's contract `contract.CPG_PARAMETERS`) and back
(:func:`params_to_msg`), and the messages it publishes, built from plain values (message
packages, no rclpy).
"""
from __future__ import annotations

from cpg_interfaces.msg import CpgParameters as CpgParametersMsg, CpgState
from cpg_node_common.contract import check_size, check_text, Refused
from cpg_node_common.stamps import ns_to_stamp
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from . import contract
from .network import CpgParameters, SCALAR_NAMES


def params_from_msg(msg, base: CpgParameters, graph) -> CpgParameters:
    """A CpgParameters message on top of `base`, checked against the edge's contract
    (`contract.CPG_PARAMETERS`); :class:`Refused` (the whole set) if anything is invalid.

    Sizes first (before any value is read), then names, then every value's range; scalars
    are always taken from the message; empty arrays leave the values unchanged.
    """
    n_names, n_lead, n_follow, n_off = (len(msg.joint_names), len(msg.phase_leaders),
                                        len(msg.phase_followers), len(msg.phase_offsets_rad))
    for label, n, most in (('joint_names', n_names, contract.MAX_NAMES),
                           ('amplitudes_rad', len(msg.amplitudes_rad), contract.MAX_NAMES),
                           ('biases_rad', len(msg.biases_rad), contract.MAX_NAMES),
                           ('phase_leaders', n_lead, contract.MAX_OFFSETS),
                           ('phase_followers', n_follow, contract.MAX_OFFSETS),
                           ('phase_offsets_rad', n_off, contract.MAX_OFFSETS)):
        reason = check_size(label, n, most)
        if reason:
            raise Refused('oversized', reason)
    reason = check_text('header.frame_id', msg.header.frame_id, contract.MAX_TEXT)
    if reason:
        raise Refused('oversized', reason)
    for label in ('joint_names', 'phase_leaders', 'phase_followers'):
        for n in getattr(msg, label):
            reason = check_text(f'a name in {label}', n, contract.MAX_TEXT)
            if reason:
                raise Refused('bad_names', reason)
    names = [str(n) for n in msg.joint_names]
    amps = list(msg.amplitudes_rad)
    biases = list(msg.biases_rad)
    if len(set(names)) != len(names):
        raise Refused('bad_names', f'joint_names repeats a joint: {names}')
    for label, arr in (('amplitudes_rad', amps), ('biases_rad', biases)):
        if arr and len(arr) != len(names):
            raise Refused('bad_names', f'{label} has {len(arr)} values for {len(names)} '
                          'joint_names; give one per joint name, or none to leave them '
                          'unchanged')
    unknown = [n for n in names if n not in graph.joints]
    if unknown:
        raise Refused('bad_names', f'unknown joint names {unknown}; this node has '
                      f'{list(graph.joints)}')
    leaders = [str(n) for n in msg.phase_leaders]
    followers = [str(n) for n in msg.phase_followers]
    offsets = list(msg.phase_offsets_rad)
    if not (len(leaders) == len(followers) == len(offsets)):
        raise Refused('bad_names', f'phase_leaders ({len(leaders)}), phase_followers '
                      f'({len(followers)}) and phase_offsets_rad ({len(offsets)}) must have '
                      'equal lengths')
    for n in leaders + followers:
        if n not in graph.joints:
            raise Refused('bad_names', f'phase offset names unknown joint {n!r}; this node '
                          f'has {list(graph.joints)}')
    for f in SCALAR_NAMES:
        contract.SCALAR_RULES[f].require(getattr(msg, f))
    contract.AMPLITUDE.require_all(amps, names)
    contract.BIAS.require_all(biases, names)
    contract.OFFSET.require_all(offsets, [f'{a}.{b}' for a, b in zip(leaders, followers)])
    contract.PERIOD.require(msg.period_s)
    changes = {f: float(getattr(msg, f)) for f in SCALAR_NAMES}
    if amps:
        changes['amplitudes_rad'] = dict(zip(names, amps))
    if biases:
        changes['biases_rad'] = dict(zip(names, biases))
    if offsets:
        pairs = list(zip(leaders, followers))
        if len(set(pairs)) != len(pairs):
            raise Refused('bad_names', 'a phase offset pair is given twice')
        both = sorted({tuple(sorted(pq)) for pq in pairs if (pq[1], pq[0]) in set(pairs)})
        if both:
            raise Refused('bad_names', f'phase offset pairs given both ways: {both}; give '
                          'each pair once, in one orientation')
        changes['phase_offsets_rad'] = dict(zip(pairs, offsets))
    try:
        p = base.updated(**changes)
        p.validate_for(graph)
    except (ValueError, TypeError) as exc:
        raise Refused('bad_names', str(exc)) from None
    return p


def params_to_msg(params: CpgParameters, stamp_ns: int = 0,
                  period_s: float = 0.0) -> CpgParametersMsg:
    """The full CpgParameters message of core parameters (every joint and every offset),
    stamped stamp_ns: the inverse of :func:`params_from_msg`."""
    m = CpgParametersMsg()
    m.header.stamp = ns_to_stamp(int(stamp_ns))
    m.period_s = float(period_s)
    for f in SCALAR_NAMES:
        setattr(m, f, float(getattr(params, f)))
    m.joint_names = list(params.amplitudes_rad)
    m.amplitudes_rad = [params.amplitudes_rad[j] for j in m.joint_names]
    m.biases_rad = [params.biases_rad[j] for j in m.joint_names]
    keys = list(params.phase_offsets_rad)
    m.phase_leaders = [k[0] for k in keys]
    m.phase_followers = [k[1] for k in keys]
    m.phase_offsets_rad = [params.phase_offsets_rad[k] for k in keys]
    return m


def joint_state(t_ns: int, names, pos, vel) -> JointState:
    """The command at t_ns: position [rad] and velocity [rad/s] of every joint."""
    msg = JointState()
    msg.header.stamp = ns_to_stamp(t_ns)
    msg.name = names
    msg.position = pos.tolist()
    msg.velocity = vel.tolist()
    return msg


def joint_trajectory(t_ns: int, names, pos, vel, h_ns: int) -> JointTrajectory:
    """A stretch from t_ns: points pos[i], vel[i] at time_from_start i h."""
    msg = JointTrajectory()
    msg.header.stamp = ns_to_stamp(t_ns)
    msg.joint_names = names
    points = []
    for i in range(len(pos)):
        pt = JointTrajectoryPoint()
        pt.positions = pos[i].tolist()
        pt.velocities = vel[i].tolist()
        sec, nsec = divmod(i * h_ns, 1_000_000_000)
        pt.time_from_start.sec = int(sec)
        pt.time_from_start.nanosec = int(nsec)
        points.append(pt)
    msg.points = points
    return msg


def cpg_state(t_ns: int, names, edge_leaders, edge_followers, pos, vel, state) -> CpgState:
    """cpg_state at t_ns; state: (x, parameters, sync errors, offsets in force) at t_ns."""
    x, p, sync, offsets = state
    msg = CpgState()
    msg.header.stamp = ns_to_stamp(t_ns)
    msg.frequency_hz = p.frequency_hz
    msg.sigma = p.sigma
    msg.joint_names = names
    msg.x = x[:, 0].tolist()
    msg.v = x[:, 1].tolist()
    msg.position_rad = pos.tolist()
    msg.velocity_rad_s = vel.tolist()
    msg.edge_leaders = edge_leaders
    msg.edge_followers = edge_followers
    msg.sync_errors_rad = sync.tolist()
    msg.edge_offsets_rad = offsets.tolist()
    return msg

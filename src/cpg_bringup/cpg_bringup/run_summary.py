"""The text of a run's summary: what `make run` prints from its summary.json, and the
windows it is measured over (`scenario_windows`).

Used by the main job after a flight and by `cpg_bringup.docs_tables`, which renders the
same lines from a committed summary into the README.
"""
from __future__ import annotations


def window_table(flight: dict) -> list:
    """The summary's per-window lines: span, mean roll, mean heading rate, altitude gain
    and the CPG's largest synchronization error (cpg_state), one line per window."""
    rows = [(name, w) for name, w in flight.items()
            if isinstance(w, dict) and 'window_s' in w and name != 'final_2s']
    if not rows:
        return []
    width = max(len(name) for name, _ in rows)
    lines = [f'{"window":<{width}}  {"t [s]":>9}  {"mean roll":>9}  {"yaw rate":>8}  '
             f'{"alt gain":>8}  CPG sync max |e|']
    lines.append(f'{"":<{width}}  {"":>9}  {"[deg]":>9}  {"[deg/s]":>8}  {"[m]":>8}  [deg]')
    for name, w in rows:
        a, b = w['window_s']
        sync = w.get('sync_max_abs_deg')
        lines.append(f'{name:<{width}}  {f"{a:g}-{b:g}":>9}  {w["mean_roll_deg"]:9.1f}  '
                     f'{w["mean_yaw_rate_deg_s"]:8.1f}  {w["altitude_gain_m"]:+8.2f}  '
                     + (f'{sync:.3g}' if sync is not None else 'no cpg_state'))
    return lines


def summary_lines(summary: dict, brief_counts: bool = False) -> list:
    """The lines `make run` prints for a run's summary.json (without the run folder).

    brief_counts: the per-topic sent/recorded/lost table as one line of totals."""
    f = summary['flight']
    lines = [
        f"scenario {summary['scenario']}: {summary['simulated_s']:.2f} of "
        f"{summary['duration_s']:g} s over ROS in "
        f"{summary['ros_wall_s']:.1f} s wall (real-time factor {summary['ros_lockstep_rtf']:.2f})",
        f"ground contact: {f['ground']['contact']}   non-finite: {not f['nonfinite']['finite']}",
    ]
    lines += window_table(f)
    missing = f.get('windows_not_reached') or []
    if missing:
        lines.append(f"not reached (the flight ended at t = {summary['simulated_s']:.2f} s): "
                     + ', '.join(missing))
    final = f.get('final') or {}
    if final:
        lines.append(f"final (t = {final.get('t_end_s', float('nan')):.1f} s): roll "
                     f"{final.get('final_roll_deg', float('nan')):.1f} deg, yaw rate "
                     f"{final.get('final_yaw_rate_deg_s', float('nan')):.1f} deg/s, altitude "
                     f"{final.get('final_altitude_m', float('nan')):.1f} m")
    if 'ros_vs_in_process' in summary:
        c = summary['ros_vs_in_process']
        lines.append(f"in-process vs ROS: largest state deviation "
                     f"{c.get('max_abs_state_deviation', float('nan')):.3g} over "
                     f"{c.get('samples', 0)} samples (in-process real-time factor "
                     f"{summary['in_process_rtf']:.1f})")
        if 'max_abs_sync_errors' in c:
            lines.append(f"in-process vs ROS: largest synchronization-error difference "
                         f"{c['max_abs_sync_errors']:.3g} rad over {c['sync_samples']} "
                         'cpg_state samples')
    counts = summary.get('topic_counts') or {}
    if counts and brief_counts:
        lost = sum(c['lost'] for c in counts.values())
        lines.append(f'{len(counts)} topics: {sum(c["sent"] for c in counts.values())} '
                     f'messages sent, {sum(c["recorded"] for c in counts.values())} '
                     f'recorded, {lost} lost')
    elif counts:
        lines.append('topic                 sent  recorded  lost')
        lines += [f'{t:<18} {c["sent"]:>7} {c["recorded"]:>9} {c["lost"]:>5}'
                  for t, c in counts.items()]
    return lines


def scenario_windows(scenario, config_dir=None) -> dict:
    """The summary's windows of a scenario, {name: (t0, t1)} [s].

    Those listed for the scenario's name in `<config_dir>/summary_windows.yaml`, else one
    per phase of its timeline: from each labelled event to the next labelled one (the
    first phase, from 0 s, is named 'start'; events at one time are one phase, named by
    the first label). Always 'final_2s', the last 2 s.
    """
    import yaml

    from .command_line import JobError
    from .loop_config import config_root
    duration = float(scenario.duration_s)
    windows = {}
    listed = {}
    path = config_root(config_dir) / 'summary_windows.yaml'
    if path.is_file():
        try:
            listed = (yaml.safe_load(path.read_text()) or {}).get(scenario.name) or {}
            windows = {str(k): (float(v[0]), float(v[1])) for k, v in listed.items()}
        except (yaml.YAMLError, AttributeError, TypeError, ValueError, IndexError) as error:
            raise JobError(f'{path}: {" ".join(str(error).split())}; each entry is '
                           'NAME: [t0_s, t1_s] under a scenario name') from None
    if not listed:
        starts = [(0.0, 'start')]
        for event in scenario.events:
            if event.label and event.t > starts[-1][0]:
                starts.append((float(event.t), event.label))
        ends = [t for t, _ in starts[1:]] + [duration]
        windows = {label: (t0, t1) for (t0, label), t1 in zip(starts, ends) if t1 > t0}
    for name, (t0, t1) in windows.items():
        if not 0.0 <= t0 < t1:
            raise JobError(f'{path}: {scenario.name}.{name} = [{t0:g}, {t1:g}]: a window '
                           'needs 0 <= t0 < t1')
    windows['final_2s'] = (max(0.0, duration - 2.0), duration)
    return windows


def reached_windows(windows: dict, t_end: float):
    """(windows cut at t_end, names of those not reached): a flight stopped early keeps
    the part of each window it flew."""
    kept = {k: (a, min(b, t_end)) for k, (a, b) in windows.items() if a < t_end}
    return kept, [k for k in windows if k not in kept]

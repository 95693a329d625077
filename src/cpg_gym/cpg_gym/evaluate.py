"""Returns of the reference policy (the controller) and a random policy on CpgFlight-v0.

    python -m cpg_gym.evaluate --episodes 8 --episode-s 10 --seed 0 [--model ppo.zip]

Each policy flies the same seeded episodes (seeds seed .. seed + episodes - 1: the same
initial states and setpoint sequences); prints a JSON line per policy with the mean and
spread of the return, the simulated seconds flown and how the episodes ended. With
--model, a stable-baselines3 PPO model (the optional training extra) is evaluated too,
deterministically.

    python -m cpg_gym.evaluate --channels [--episode-s 5]

instead holds each action channel at -1 and at +1 (the others 0) from one seeded start
and prints, per run, the wingbeat means over the last second (airspeed, climb rate, turn
rate, roll) or the departure: what an action of one bound does (docs/gym.md).
"""
from __future__ import annotations

import argparse
import json
import math
import time

import gymnasium
import numpy as np

import cpg_gym  # noqa: F401  (registers CpgFlight-v0)
from cpg_gym.policies import RandomPolicy, reference_policy, rollout


def evaluate(policy, episodes: int, seed: int, **env_kwargs) -> dict:
    env = gymnasium.make('CpgFlight-v0', **env_kwargs)
    runs = [rollout(env, policy, seed + k) for k in range(episodes)]
    returns = np.array([r['return'] for r in runs])
    ended = [r['termination'] for r in runs if r['termination']]
    return {'episodes': episodes, 'seed': seed, 'return_mean': round(float(returns.mean()), 4),
            'return_min': round(float(returns.min()), 4),
            'return_max': round(float(returns.max()), 4),
            'flown_s_mean': round(float(np.mean([r['t_s'] for r in runs])), 3),
            'terminated': len(ended), 'terminations': sorted(set(
                e.split(':')[0] for e in ended))}


def channel_table(episode_s: float, seed: int, **env_kwargs) -> list:
    """Each channel held at -1 and +1 from the same start (fixed setpoint): what it does."""
    from cpg_gym.loop_adapter import CORRECTION_NAMES
    env = cpg_gym.CpgFlightEnv(episode_s=episode_s, fixed_setpoint=(5.6, 0.2, 0.0),
                               **env_kwargs)
    names = cpg_gym.OBSERVATION_NAMES
    i_air, i_climb, i_turn = (names.index(n) for n in (
        'beat_airspeed', 'beat_climb_rate', 'beat_turn_rate'))
    rows = []
    for channel in [None] + list(range(len(CORRECTION_NAMES))):
        for sign in ((0.0,) if channel is None else (-1.0, 1.0)):
            action = np.zeros(len(CORRECTION_NAMES), dtype=np.float32)
            if channel is not None:
                action[channel] = sign
            obs, _ = env.reset(seed=seed)
            means, info = [], {}
            while True:
                obs, _, terminated, truncated, info = env.step(action)
                means.append((obs[i_air], obs[i_climb], obs[i_turn], obs[3]))
                if terminated or truncated:
                    break
            last = np.mean(np.array(means[-100:]), axis=0)
            bound = env.config.correction_bounds[channel] if channel is not None else 0.0
            rows.append({
                'channel': 'none' if channel is None else CORRECTION_NAMES[channel],
                'action': sign,
                'correction': round(sign * bound, 6) if channel != 0 else sign * bound,
                'unit': 'Hz' if channel == 0 else 'rad',
                'flown_s': round(info['t'], 2), 'termination': info['termination'],
                'airspeed_m_s': round(float(last[0]), 2),
                'climb_rate_m_s': round(float(last[1]), 2),
                'turn_rate_deg_s': round(math.degrees(float(last[2])), 1),
                'roll_deg': round(math.degrees(float(last[3])), 1)})
    return rows


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--episodes', type=int, default=8)
    parser.add_argument('--episode-s', type=float, default=10.0)
    parser.add_argument('--seed', type=int, default=0)
    parser.add_argument('--action-period', choices=('control', 'wingbeat'), default='control')
    parser.add_argument('--model', help='a stable-baselines3 PPO .zip to evaluate as well')
    parser.add_argument('--channels', action='store_true',
                        help='the per-channel table instead (each channel at -1 and +1)')
    args = parser.parse_args(argv)
    if args.channels:
        for row in channel_table(args.episode_s, args.seed,
                                 action_period=args.action_period):
            print(json.dumps(row), flush=True)
        return 0
    kwargs = {'episode_s': args.episode_s, 'action_period': args.action_period}
    policies = {'reference': reference_policy(),
                'random': RandomPolicy(np.random.default_rng(args.seed))}
    if args.model:
        from cpg_gym.train_ppo import NormalizedPolicy
        policies['ppo'] = NormalizedPolicy.load(args.model)
    for name, policy in policies.items():
        t0 = time.perf_counter()
        result = evaluate(policy, args.episodes, args.seed, **kwargs)
        result.update(policy=name, episode_s=args.episode_s,
                      action_period=args.action_period,
                      wall_s=round(time.perf_counter() - t0, 2))
        print(json.dumps(result), flush=True)
    return 0


if __name__ == '__main__':
    raise SystemExit(main())

"""Returns of the reference policy (the controller) and a random policy on CpgFlight-v0.

    python -m cpg_gym.evaluate --episodes 8 --episode-s 10 --seed 0 [--model ppo.zip]

Each policy flies the same seeded episodes (seeds seed .. seed + episodes - 1: the same
initial states and setpoint sequences); prints a JSON line per policy with the mean and
spread of the return, the simulated seconds flown and how the episodes ended. With
--model, a stable-baselines3 PPO model (the optional training extra) is evaluated too,
deterministically.
"""
from __future__ import annotations

import argparse
import json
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


class ModelPolicy:
    """A stable-baselines3 model as a policy (deterministic actions)."""

    def __init__(self, path: str):
        from stable_baselines3 import PPO
        self.model = PPO.load(path, device='cpu')

    def __call__(self, obs):
        action, _ = self.model.predict(obs, deterministic=True)
        return action


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--episodes', type=int, default=8)
    parser.add_argument('--episode-s', type=float, default=10.0)
    parser.add_argument('--seed', type=int, default=0)
    parser.add_argument('--action-period', choices=('control', 'wingbeat'), default='control')
    parser.add_argument('--model', help='a stable-baselines3 PPO .zip to evaluate as well')
    args = parser.parse_args(argv)
    kwargs = {'episode_s': args.episode_s, 'action_period': args.action_period}
    policies = {'reference': reference_policy(),
                'random': RandomPolicy(np.random.default_rng(args.seed))}
    if args.model:
        policies['ppo'] = ModelPolicy(args.model)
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

"""Steps per second of the vector environment: `python -m cpg_gym.bench`.

Prints one JSON line: env-steps per second (all vehicles) of wall time and of this
process's CPU time (the machine may be shared: the load average is printed too), simulated
seconds per wall second, for `--num-envs` vehicles stepped by the reference policy (zero
corrections; the vehicles fly their episodes, ended ones are reset in the steps that
follow).
"""
from __future__ import annotations

import argparse
import json
import os
import time

import gymnasium
import numpy as np

import cpg_gym  # noqa: F401  (registers CpgFlight-v0)
from cpg_gym.policies import RandomPolicy, reference_policy


def bench(num_envs: int, steps: int, action_period: str, policy: str, seed: int) -> dict:
    t0 = time.perf_counter()
    env = gymnasium.make_vec('CpgFlight-v0', num_envs=num_envs,
                             vectorization_mode='vector_entry_point',
                             action_period=action_period)
    build_s = time.perf_counter() - t0
    pi = reference_policy(env) if policy == 'reference' else \
        RandomPolicy(np.random.default_rng(seed))
    obs, _ = env.reset(seed=seed)
    env.step(pi(obs))                   # first step outside the clock
    ticks = env.unwrapped.tasks[0].ticks_per_step
    ends = 0
    t0, c0 = time.perf_counter(), time.process_time()
    for _ in range(steps):
        obs, _, terminated, truncated, _ = env.step(pi(obs))
        ends += int(np.count_nonzero(terminated | truncated))
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    env_steps = steps * num_envs
    return {'num_envs': num_envs, 'action_period': action_period, 'policy': policy,
            'steps': steps, 'wall_s': round(wall, 3),
            'env_steps_per_s': round(env_steps / wall, 1),
            'sim_s_per_wall_s': round(env_steps * ticks * 0.01 / wall, 2),
            'cpu_s': round(cpu, 3), 'env_steps_per_cpu_s': round(env_steps / cpu, 1),
            'load_average_1min': round(os.getloadavg()[0], 2),
            'episodes_ended': ends, 'build_and_warmup_s': round(build_s, 2)}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--num-envs', type=int, default=16)
    parser.add_argument('--steps', type=int, default=100, help='vector steps timed')
    parser.add_argument('--action-period', choices=('control', 'wingbeat'), default='control')
    parser.add_argument('--policy', choices=('reference', 'random'), default='reference')
    parser.add_argument('--seed', type=int, default=0)
    args = parser.parse_args(argv)
    print(json.dumps(bench(args.num_envs, args.steps, args.action_period, args.policy,
                           args.seed)))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())

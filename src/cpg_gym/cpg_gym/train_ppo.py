"""Train a PPO policy on CpgFlight-v0 with stable-baselines3 (the optional extra).

    .venv/bin/pip install -r requirements-train.txt
    python -m cpg_gym.train_ppo --out runs/ppo --timesteps 1000000 --max-wall-s 2700

The policy is a residual on the controller: its actions are corrections of the CPG
parameters the controller sets, and its Gaussian starts narrow (log std -2, i.e. 0.14 of
the correction bounds) around zero, the reference policy. Observations and rewards are
normalized by running statistics (VecNormalize); the observation statistics are saved
beside the model (obs_norm.npz) and `cpg_gym.evaluate --model` applies them.

Every --eval-every steps the current policy flies --eval-episodes fixed seeded episodes
(deterministic actions) and the mean return goes to learning_curve.csv with the wall time;
at the end learning_curve.png shows it against the reference and random policies' returns
on the same episodes, and summary.json the figures.
"""
from __future__ import annotations

import argparse
import csv
import json
import pathlib
import time

import gymnasium
import numpy as np

import cpg_gym  # noqa: F401  (registers CpgFlight-v0)
from cpg_gym.policies import RandomPolicy, reference_policy, rollout


class NormalizedPolicy:
    """A model plus saved observation statistics as a policy (deterministic actions)."""

    def __init__(self, model, mean, var, clip: float, eps: float):
        self.model, self.mean, self.std = model, mean, np.sqrt(var + eps)
        self.clip = clip

    @classmethod
    def load(cls, model_path: str):
        from stable_baselines3 import PPO
        path = pathlib.Path(model_path)
        stats = np.load(path.with_name('obs_norm.npz'))
        return cls(PPO.load(str(path), device='cpu'), stats['mean'], stats['var'],
                   float(stats['clip']), float(stats['eps']))

    def __call__(self, obs):
        z = np.clip((np.asarray(obs) - self.mean) / self.std, -self.clip, self.clip)
        action, _ = self.model.predict(z.astype(np.float32), deterministic=True)
        return action


def mean_return(policy, seeds, env_kwargs) -> float:
    env = gymnasium.make('CpgFlight-v0', **env_kwargs)
    return float(np.mean([rollout(env, policy, s)['return'] for s in seeds]))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--out', type=pathlib.Path, required=True)
    parser.add_argument('--timesteps', type=int, default=1_000_000)
    parser.add_argument('--max-wall-s', type=float, default=3600.0,
                        help='stop training after this much wall time')
    parser.add_argument('--n-envs', type=int, default=4)
    parser.add_argument('--episode-s', type=float, default=5.0)
    parser.add_argument('--action-period', choices=('control', 'wingbeat'), default='control')
    parser.add_argument('--eval-every', type=int, default=25_000)
    parser.add_argument('--eval-episodes', type=int, default=4)
    parser.add_argument('--seed', type=int, default=0)
    args = parser.parse_args(argv)

    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import VecNormalize
    torch.set_num_threads(1)

    args.out.mkdir(parents=True, exist_ok=True)
    env_kwargs = {'episode_s': args.episode_s, 'action_period': args.action_period}
    eval_seeds = [10_000 + k for k in range(args.eval_episodes)]
    t_ref = time.perf_counter()
    baselines = {'reference': mean_return(reference_policy(), eval_seeds, env_kwargs),
                 'random': mean_return(RandomPolicy(np.random.default_rng(args.seed)),
                                       eval_seeds, env_kwargs)}
    print(json.dumps({'baselines': baselines,
                      'wall_s': round(time.perf_counter() - t_ref, 1)}), flush=True)

    venv = make_vec_env(lambda: gymnasium.make('CpgFlight-v0', **env_kwargs),
                        n_envs=args.n_envs, seed=args.seed)
    venv = VecNormalize(venv, norm_obs=True, norm_reward=True, clip_obs=10.0, gamma=0.99)
    model = PPO('MlpPolicy', venv, n_steps=1024, batch_size=256, n_epochs=10,
                learning_rate=3e-4, gamma=0.99, gae_lambda=0.95, clip_range=0.2,
                ent_coef=0.0, seed=args.seed, device='cpu', verbose=0,
                policy_kwargs={'log_std_init': -2.0, 'net_arch': [64, 64]})
    rows = []
    started = time.perf_counter()

    def evaluate(steps: int) -> None:
        rms = venv.obs_rms
        policy = NormalizedPolicy(model, rms.mean, rms.var, venv.clip_obs, venv.epsilon)
        ret = mean_return(policy, eval_seeds, env_kwargs)
        rows.append({'timesteps': steps, 'wall_s': round(time.perf_counter() - started, 1),
                     'eval_return': round(ret, 4)})
        print(json.dumps(rows[-1]), flush=True)
        with open(args.out / 'learning_curve.csv', 'w', newline='') as f:
            w = csv.DictWriter(f, fieldnames=list(rows[0]))
            w.writeheader()
            w.writerows(rows)
        model.save(args.out / 'model.zip')
        np.savez(args.out / 'obs_norm.npz', mean=rms.mean, var=rms.var, clip=venv.clip_obs,
                 eps=venv.epsilon)

    class Eval(BaseCallback):
        def __init__(self):
            super().__init__()
            self.next_eval = args.eval_every

        def _on_step(self) -> bool:
            if self.num_timesteps >= self.next_eval:
                self.next_eval += args.eval_every
                evaluate(self.num_timesteps)
            return time.perf_counter() - started < args.max_wall_s

    evaluate(0)
    model.learn(total_timesteps=args.timesteps, callback=Eval())
    if rows[-1]['timesteps'] != model.num_timesteps:
        evaluate(model.num_timesteps)
    best = max(rows, key=lambda r: r['eval_return'])
    summary = {'baselines': baselines, 'final': rows[-1], 'best': best,
               'env_kwargs': env_kwargs, 'n_envs': args.n_envs, 'seed': args.seed,
               'eval_seeds': eval_seeds}
    (args.out / 'summary.json').write_text(json.dumps(summary, indent=2))
    print(json.dumps(summary), flush=True)
    plot(rows, baselines, args.out / 'learning_curve.png')
    return 0


def plot(rows, baselines, path) -> None:
    """The learning curve: evaluation return against steps (wall time on top).

    Again from a run's files: plot(rows of learning_curve.csv, summary['baselines'], png)."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(7, 4))
    steps = [r['timesteps'] for r in rows]
    ax.plot(steps, [r['eval_return'] for r in rows], 'o-', label='PPO (deterministic)')
    ax.axhline(baselines['reference'], color='k', ls='--', label='reference (the controller)')
    ax.axhline(baselines['random'], color='r', ls=':', label='random')
    top = ax.secondary_xaxis('top', functions=(
        lambda s: np.interp(s, steps, [r['wall_s'] / 60 for r in rows]),
        lambda m: np.interp(m, [r['wall_s'] / 60 for r in rows], steps)))
    last_min = rows[-1]['wall_s'] / 60
    top.set_xticks([m for m in range(0, int(last_min) + 1, 5)])
    top.set_xlabel('wall time [min]')
    ax.set_xlabel('environment steps')
    ax.set_ylabel('mean return (fixed seeds)')
    ax.legend(loc='best')
    fig.tight_layout()
    fig.savefig(path, dpi=120)


if __name__ == '__main__':
    raise SystemExit(main())

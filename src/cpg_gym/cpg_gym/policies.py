"""Policies on CpgFlight-v0's interface, and a seeded rollout to compare them."""
from __future__ import annotations

import numpy as np

from .loop_adapter import N_CORRECTIONS


class ReferencePolicy:
    """The project's flight controller as a policy: a zero correction, so the CPG gets
    exactly the parameters the controller sets (a baseline any learner must beat).

    __call__(obs) -> action: obs (22,) or (N, 22); action (5,) or (N, 5) float32.
    """

    def __call__(self, obs) -> np.ndarray:
        obs = np.asarray(obs)
        shape = obs.shape[:-1] + (N_CORRECTIONS,)
        return np.zeros(shape, dtype=np.float32)

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        """stable-baselines3's policy interface."""
        return self(obs), state


class RandomPolicy:
    """Uniform actions in [-1, 1]^5 from an injected numpy Generator."""

    def __init__(self, rng: np.random.Generator):
        self.rng = rng

    def __call__(self, obs) -> np.ndarray:
        obs = np.asarray(obs)
        shape = obs.shape[:-1] + (N_CORRECTIONS,)
        return self.rng.uniform(-1.0, 1.0, shape).astype(np.float32)


def reference_policy(env=None) -> ReferencePolicy:
    """The controller as a policy for `env` (any CpgFlight-v0, single or vector)."""
    if env is not None:
        space = getattr(env, 'single_action_space', None) or env.action_space
        if space.shape[-1] != N_CORRECTIONS:
            raise ValueError(f'{env}: action shape {space.shape}, not CpgFlight-v0\'s '
                             f'({N_CORRECTIONS},)')
    return ReferencePolicy()


def rollout(env, policy, seed: int, max_steps: int | None = None) -> dict:
    """One seeded episode of `policy` on a single env: return, steps, simulated seconds,
    the termination reason ('' when the time limit ended it)."""
    obs, _ = env.reset(seed=seed)
    total, steps, info = 0.0, 0, {}
    while True:
        obs, reward, terminated, truncated, info = env.step(policy(obs))
        total += reward
        steps += 1
        if terminated or truncated or (max_steps is not None and steps >= max_steps):
            break
    return {'return': total, 'steps': steps, 't_s': info.get('t', 0.0),
            'termination': info.get('termination', '')}

"""CpgFlight-v0: a policy corrects the CPG parameters the flight controller sets.

The single environment (`CpgFlightEnv`, a `gymnasium.Env`) and the vector one
(`CpgFlightVectorEnv`, a `gymnasium.vector.VectorEnv`, for
`gymnasium.make_vec('CpgFlight-v0', num_envs=N, vectorization_mode='vector_entry_point')`)
fly the same `FlightTask`s; docs/gym.md has the action, observation, reward and termination.
"""
from __future__ import annotations

import gymnasium
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from .loop_adapter import N_CORRECTIONS, advance_batch
from .task import N_OBS, OBS_LIMIT, FlightTask, FlightTaskConfig


def _spaces():
    obs = spaces.Box(-OBS_LIMIT, OBS_LIMIT, shape=(N_OBS,), dtype=np.float32)
    act = spaces.Box(-1.0, 1.0, shape=(N_CORRECTIONS,), dtype=np.float32)
    return obs, act


class CpgFlightEnv(gymnasium.Env):
    """One vehicle. Keyword arguments: the fields of `FlightTaskConfig`.

    reset(seed=..., options={'setpoint': (airspeed, climb rate, turn rate)}) holds that
    setpoint for the episode instead of drawing them.
    """

    metadata = {'render_modes': []}

    def __init__(self, **kwargs):
        self.config = FlightTaskConfig.from_kwargs(**kwargs)
        self.task = FlightTask(self.config)
        self.observation_space, self.action_space = _spaces()

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        setpoint = (options or {}).get('setpoint')
        obs = self.task.reset(self.np_random, setpoint=setpoint)
        return obs, {'setpoint': self.task.setpoint.copy()}

    def step(self, action):
        if self.task.ended:
            raise RuntimeError('step() after the episode ended: call reset()')
        task = self.task
        task.begin_step(action)
        advance_batch([task.adapter], task.ticks_per_step,
                      lambda i, x, event: task.on_tick(x, event))
        return task.end_step()


class CpgFlightVectorEnv(VectorEnv):
    """N vehicles stepped together through `_step_batch` (next-step autoreset).

    reset(seed=s) seeds vehicle i with s + i, so vehicle i flies what `CpgFlightEnv`
    reset with seed s + i flies (tested). Keyword arguments: those of `CpgFlightEnv`.
    """

    metadata = {'render_modes': [], 'autoreset_mode': AutoresetMode.NEXT_STEP}

    def __init__(self, num_envs: int = 1, **kwargs):
        kwargs.pop('max_episode_steps', None)   # the episode length is episode_s
        if num_envs < 1:
            raise ValueError(f'num_envs = {num_envs}: must be >= 1')
        self.config = FlightTaskConfig.from_kwargs(**kwargs)
        warm = self.config.warm()
        self.num_envs = int(num_envs)
        self.tasks = [FlightTask(self.config, warm) for _ in range(self.num_envs)]
        self.single_observation_space, self.single_action_space = _spaces()
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self._rngs = [None] * self.num_envs
        self._autoreset = np.zeros(self.num_envs, dtype=bool)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        if seed is None:
            seeds = [None] * self.num_envs
        elif isinstance(seed, int):
            seeds = [seed + i for i in range(self.num_envs)]
        else:
            seeds = list(seed)
        setpoint = (options or {}).get('setpoint')
        obs = np.empty((self.num_envs, N_OBS), dtype=np.float32)
        for i, task in enumerate(self.tasks):
            self._rngs[i] = np.random.Generator(np.random.PCG64(seeds[i])) \
                if seeds[i] is not None else (self._rngs[i] or np.random.default_rng())
            obs[i] = task.reset(self._rngs[i], setpoint=setpoint)
        self._autoreset[:] = False
        return obs, {}

    def step(self, actions):
        return self._step_batch(np.asarray(actions, dtype=float))

    def _step_batch(self, actions: np.ndarray):
        """One step of every vehicle: corrections set, loops advanced (advance_batch, the
        batched runner's place), then observations, rewards and ends; vehicles whose episode
        ended at the previous step are reset instead (next-step autoreset: reward 0)."""
        n = self.num_envs
        obs = np.empty((n, N_OBS), dtype=np.float32)
        rewards = np.zeros(n)
        terminated = np.zeros(n, dtype=bool)
        truncated = np.zeros(n, dtype=bool)
        flying = []
        for i, task in enumerate(self.tasks):
            if self._autoreset[i]:
                obs[i] = task.reset(self._rngs[i])
                flying.append(None)
            else:
                task.begin_step(actions[i])
                flying.append(task.adapter)
        ticks = self.tasks[0].ticks_per_step
        advance_batch(flying, ticks, lambda i, x, event: self.tasks[i].on_tick(x, event))
        for i, task in enumerate(self.tasks):
            if flying[i] is None:
                continue
            obs[i], rewards[i], terminated[i], truncated[i], _ = task.end_step()
        self._autoreset = terminated | truncated
        return obs, rewards, terminated, truncated, {}


def make_vector_env(num_envs: int = 1, **kwargs) -> CpgFlightVectorEnv:
    """The vector entry point of CpgFlight-v0."""
    return CpgFlightVectorEnv(num_envs=num_envs, **kwargs)

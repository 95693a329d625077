"""cpg_gym: Gymnasium environments over the in-process closed loop (no ROS).

Importing it registers `CpgFlight-v0` (and its vector entry point). docs/gym.md.
"""
import gymnasium

from .env import CpgFlightEnv, CpgFlightVectorEnv
from .policies import RandomPolicy, ReferencePolicy, reference_policy
from .task import OBSERVATION_NAMES, FlightTaskConfig

ENV_ID = 'CpgFlight-v0'

if ENV_ID not in gymnasium.registry:
    gymnasium.register(id=ENV_ID, entry_point='cpg_gym.env:CpgFlightEnv',
                       vector_entry_point='cpg_gym.env:make_vector_env')

__all__ = ['ENV_ID', 'CpgFlightEnv', 'CpgFlightVectorEnv', 'FlightTaskConfig',
           'OBSERVATION_NAMES', 'RandomPolicy', 'ReferencePolicy', 'reference_policy']

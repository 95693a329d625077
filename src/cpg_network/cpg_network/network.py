"""The coupled Hopf-oscillator network of Dorothy and Chung, Eq. (2), with its parameters
and its configuration, in three modules: `parameters` (CpgParameters, Table 1, the flat
names), `integrator` (CpgNetwork: Eq. 2 integrated, the split cycle of Eq. 3, the
synchronized ramp; its docstring has the model and the choices) and `config`
(NetworkConfig, default_network). Their names are reachable here.

Numpy only (no rclpy).
"""
from __future__ import annotations

from .config import NetworkConfig, default_network, parameters_from_ros_yaml  # noqa: F401
from .integrator import CpgNetwork  # noqa: F401
from .parameters import (DEFAULT_FREQUENCY_HZ, MAX_STIFFNESS_STEP,  # noqa: F401
                         MAX_SYNCHRONIZED_RAMP_S, MIN_STEPS_PER_CYCLE, REST_RADIUS_FRACTION,
                         SCALAR_NAMES, TABLE1_AMPLITUDE_DEG, TABLE1_BIAS_DEG,
                         TABLE1_CONVERGENCE_RATE, TABLE1_COUPLING_GAIN, CpgParameters,
                         check_step_size, flat_names, from_flat, joint_kind, to_flat)

"""The CPG node's input contract: the `cpg_parameters` topic and the node's parameters.

One range per CPG quantity, used by both paths (the topic in radians, the parameters in
degrees: the same bounds), and the time and size bounds of the topic. The node checks
with these objects; docs/faults.md's table is generated from them.
"""
from __future__ import annotations

import math

from cpg_node_common.contract import EdgeContract, numeric, text_rule

DEG = math.pi / 180.0
MAX_PERIOD_S = 1.0          # the controller's period_s range ends here too
MAX_NAMES = 16              # joint names in a set (a graph here has 6 or 8)
MAX_OFFSETS = 64            # phase-offset pairs in a set
MAX_TEXT = 256              # characters of a name or frame_id
MAX_MESSAGE_BYTES = 65536   # serialized set; a full set of 8 joints is under 2 kB
SET_REFUSED = 'the whole set refused, the last good set stays in force'

# name: (description, lo, hi, unit); the descriptors of the node's parameters and the
# topic's checks both come from here.
SCALARS = {
    'frequency_hz': ('flapping frequency omega / (2 pi) [Hz], > 0', 0.01, 50.0, 'Hz'),
    'sigma': ('Hopf bifurcation parameter (Eq. 1): +1 flapping, -1 gliding', -1.0, 1.0, ''),
    'split_cycle_delta_rad_s': ('split-cycle delta of Eq. (3) [rad/s], 0 <= delta < omega/2; '
                                '0 = symmetric stroke', 0.0, 150.0, 'rad/s'),
    'coupling_gain': ('coupling gain k of Eq. (2), >= 0 (Table 1: 50)', 0.0, 1000.0, ''),
    'convergence_rate': ('convergence rate lambda of Eq. (1), > 0 (Table 1: 10)', 1e-3, 1000.0,
                         '1/s'),
    'synchronized_ramp_s': ('changes of the phase offsets and amplitudes: 0 = Eq. (2), in '
                            'force at once, the coupling pulls; T > 0 = the values in force '
                            'ramp to new ones over T [s] with the oscillators turned and '
                            'scaled along, synchronized throughout (docs/cpg_network.md)',
                            0.0, 10.0, 's'),
}

SCALAR_RULES = {n: numeric(n, lo, hi, unit, SET_REFUSED, 'out_of_range')
                for n, (_, lo, hi, unit) in SCALARS.items()}
AMPLITUDE = numeric('amplitudes_rad', 1e-3, 180.0, 'deg', SET_REFUSED, 'out_of_range',
                    scale=DEG, what='parameter amplitude_deg.<joint>')
BIAS = numeric('biases_rad', -180.0, 180.0, 'deg', SET_REFUSED, 'out_of_range', scale=DEG,
               what='parameter bias_deg.<joint>')
OFFSET = numeric('phase_offsets_rad', -360.0, 360.0, 'deg', SET_REFUSED, 'out_of_range',
                 scale=DEG, what='parameter phase_offset_deg.<i>.<j>; a pair given once, in '
                 'one orientation')
PERIOD = numeric('period_s', 0.0, MAX_PERIOD_S, 's', SET_REFUSED, 'out_of_range',
                 what='0 = no lockstep promise')

CPG_PARAMETERS = EdgeContract(
    'cpg_parameters (topic) -> cpg_network', 'cpg_interfaces/CpgParameters',
    (text_rule('(serialized message)', f'at most {MAX_MESSAGE_BYTES} bytes, checked before '
               'it is deserialized', SET_REFUSED, 'oversized'),
     text_rule('joint_names, phase_leaders, phase_followers',
               f'at most {MAX_NAMES} joint names and {MAX_OFFSETS} offset pairs, names of '
               f'at most {MAX_TEXT} characters, checked before the values are read; '
               'joints of the node\'s graph, none twice', SET_REFUSED, 'bad_names'),
     text_rule('amplitudes_rad, biases_rad', 'one per joint name, or none (unchanged)',
               SET_REFUSED, 'bad_names'),
     text_rule('header.frame_id', f'at most {MAX_TEXT} characters', SET_REFUSED,
               'oversized'),
     *SCALAR_RULES.values(), AMPLITUDE, BIAS, OFFSET, PERIOD,
     text_rule('frequency_hz, split_cycle_delta_rad_s, coupling_gain, convergence_rate '
               'with step_size_s', 'integrable by the fixed RK4 step (>= 20 steps per '
               'cycle, fastest decay inside the stability limit; delta < omega / 2)',
               SET_REFUSED, 'not_integrable'),
     text_rule('header.stamp', 'lockstep: not before the newest accepted set, at most '
               'max_parameters_lead_s (1 s) ahead of the CPG\'s own time (not of the last '
               'set); clock pacing: at most max_parameters_lead_s ahead of the node clock',
               SET_REFUSED, 'stamp_backwards / stamp_ahead'),
     text_rule('(the same set again)', 'applied once', 'ignored, counted',
               'repeated_cpg_parameters')),
    note='The node\'s CPG parameters (frequency_hz, sigma, ..., amplitude_deg.<joint>, '
         'bias_deg.<joint>, phase_offset_deg.<i>.<j>) have the same ranges, in degrees; '
         'a SetParameters call outside them is refused with the reason, nothing changed.')

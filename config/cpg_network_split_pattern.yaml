# Network file (graph and per-joint patterns) for cpg_network_node's `network_file`:
# split-cycle on both flap joints made by the pattern layer (Section II.B, Fig. 4,
# second method), the other joints plain sinusoids. first_half_fraction is the share
# of the period spent going from the top of the stroke to the bottom (the v > 0
# half of Eq. 3); 0.5625 = what Eq. (3) gives at 9 Hz with delta = 0.2 omega.
graph:
  builtin: configuration_a
patterns:
  right_flap: {type: split_cycle, first_half_fraction: 0.5625}
  left_flap: {type: split_cycle, first_half_fraction: 0.5625}

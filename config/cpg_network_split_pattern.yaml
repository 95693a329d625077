# Network file (graph and per-joint patterns) for cpg_network_node's `network_file`:
# split-cycle on both flap joints made by the pattern layer (Section II.B, Fig. 4,
# second method), the other joints plain sinusoids. first_half_fraction is the share
# of the period spent going from the top of the stroke to the bottom (the v > 0
# half of Eq. 3); the falling half of Eq. 3 lasts pi/(omega - delta), a fraction
# omega / (2 (omega - delta)) of the period: 0.5625 is delta = omega / 9 (0.625 would be 0.2 omega).
graph:
  builtin: configuration_a
patterns:
  right_flap: {type: split_cycle, first_half_fraction: 0.5625}
  left_flap: {type: split_cycle, first_half_fraction: 0.5625}

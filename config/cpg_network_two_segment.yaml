# cpg_network_node with the two-segment wing (Section V): adds right_wing_fold and
# left_wing_fold, each coupled to its wing's flap. The per-joint values not given here
# keep their defaults (fold: amplitude 30 deg, bias 0, Delta_fold,flap = -90 deg, both
# placeholders: the paper gives no values).
cpg_network:
  ros__parameters:
    graph: two_segment_wing
    amplitude_deg:
      right_wing_fold: 30.0
      left_wing_fold: 30.0

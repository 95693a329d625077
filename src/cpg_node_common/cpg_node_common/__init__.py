"""What the three node packages share on the ROS side (not their cores, which meet only
on topics): `node_main.run` (their main()), `descriptors` and `param_guard` (parameters),
`stamps`, `contract` (input contracts), `clock_guard`, `publications` (the runs'
sent-vs-recorded check), and `rep103`, the REP-103 conversions (pure numpy; the cores use
them too).

Nothing is imported here: `import cpg_node_common.rep103` pulls in no rclpy.
"""

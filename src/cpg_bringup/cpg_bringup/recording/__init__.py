"""Recording of topics to rosbag2-layout MCAP bags and reading them back into numpy arrays.

``msgdefs``: ros2msg schema texts. ``qos``: recording QoS rules. ``bag``: the
bag writer. ``reader``: ``load(path)`` and the ``python -m
cpg_bringup.recording.reader`` command.
"""

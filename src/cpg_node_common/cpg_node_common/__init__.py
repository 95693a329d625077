"""What the three node packages share on the ROS side (not their cores, which meet only
on topics): publication counting for the runs' sent-vs-recorded check."""

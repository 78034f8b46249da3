"""The ROS loop as a whole: bringup and supervision of the nodes, the ROS runner of
campaigns, MCAP recording and reading, per-process domains, and hil-check."""

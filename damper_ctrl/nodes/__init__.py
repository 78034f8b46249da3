"""The damper side's ROS nodes (damper_ctrl, current_driver): thin glue over the core."""

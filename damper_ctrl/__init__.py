"""The damper side: MR dampers, current driver and control laws (damper_ctrl.core) and
their ROS nodes (damper_ctrl.nodes)."""

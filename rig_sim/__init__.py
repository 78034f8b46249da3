"""The rig emulator: its physics core (rig_sim.core) and its ROS node (rig_sim.node)."""

# A lock-step recorder's acknowledgement: everything of run run_id up to and including
# step_index has been handed to its file writer (rigctl record writes it to disk within
# its checkpoint interval, 0.5 s). rig_sim (parameter recorders >= 1) does not publish a
# step more than recorder_max_lag_steps ahead of the slowest recorder's acknowledgement,
# so a lock-step recording cannot drop a step (docs/recording.md).

# Stamp: wall-clock time of the acknowledgement (the recorder's system clock).
std_msgs/Header header

# Run the acknowledged steps belong to (RigSensors.run_id).
uint64 run_id

# Newest step whose /rig/sensors (and /rig/state, if recorded) are written.
uint64 step_index

# The recorder's fully qualified node name: rig_sim tracks each recorder by it.
string recorder

# What the roller rig's sensors measure at one control step: the only input a
# damper controller gets (it never sees the simulator's hidden state).
# Axes follow REP 103: x forward, y to the left, z up.

# Stamp in simulation time (rig_sim publishes /clock as step_index * control period).
std_msgs/Header header

# Run this reading belongs to: a random non-zero number rig_sim picks at start (or its
# run_id parameter). Every answer carries it back. A peer follows one run at a time
# and rejects readings of another run (a second rig in the domain, a stray message)
# until its run has been silent for run_switch_silence_s; then it adopts the new run
# and resets its state, as a restarted node would (docs/hil.md, "Run identity").
uint64 run_id

# Control step this reading belongs to (0, 1, 2, ...). Answers name this index.
uint64 step_index

# Roller surface speed, i.e. the emulated running speed [m/s].
float64 roller_speed

# Names of the bogie-frame accelerometer positions, in the order of
# bogie_frame_lateral_accel: two per bogie, bogies front to rear, e.g.
# front_bogie_front_end, front_bogie_rear_end, rear_bogie_front_end, rear_bogie_rear_end.
string[] bogie_frame_accel_locations

# Lateral acceleration of the bogie frame above the axle boxes [m/s^2].
float64[] bogie_frame_lateral_accel

# Names of the carbody accelerometer positions, in the order of
# carbody_lateral_accel: front (above the front bogie centre), centre, rear
# (above the rear bogie centre).
string[] carbody_accel_locations

# Lateral acceleration of the carbody floor at those positions [m/s^2].
float64[] carbody_lateral_accel

# Names of the MR dampers, in the order of the damper arrays, e.g.
# front_bogie_left, front_bogie_right, rear_bogie_left, rear_bogie_right.
string[] damper_names

# Damper stroke: lateral displacement of the carbody attachment point minus
# that of the bogie attachment point [m] (positive: carbody to the left).
float64[] damper_stroke

# Time derivative of damper_stroke [m/s].
float64[] damper_stroke_rate

# Ground truth of the emulated vehicle on the rollers at one control step, for
# inspection, recording and tests. Controllers must not subscribe to it.

# Stamp in simulation time.
std_msgs/Header header

# Run this state belongs to (the run_id of /rig/sensors).
uint64 run_id

# Control step this state belongs to.
uint64 step_index

# Roller surface speed, i.e. running speed [m/s].
float64 speed

# Travelled distance on the rollers since the start [m]: the roller speed
# integrated over the steps (sum of speed x control period).
float64 distance

# Names of the degrees of freedom, in the order of position and velocity, as
# body.dof, e.g. carbody.lateral, carbody.yaw, front_bogie.roll, wheelset_1.lateral.
string[] dof_names

# Generalised coordinates: lateral displacements [m], yaw and roll angles [rad].
float64[] position

# Their time derivatives [m/s] and [rad/s].
float64[] velocity

# Names of the wheelsets, front to rear, in the order of the per-wheelset arrays.
string[] wheelset_names

# Roller lateral alignment under each wheelset [m] (the excitation input).
float64[] excitation_lateral

# Roller cross-level under each wheelset [rad].
float64[] excitation_cross_level

# Total lateral wheel-roller contact force on each wheelset (both wheels) [N].
float64[] lateral_contact_force

# Damper forces acting on the vehicle during this step [N], in the order of
# damper_names (the forces answering the previous step: one control period of
# transport delay, as in a sampled hardware loop).
string[] damper_names
float64[] damper_force

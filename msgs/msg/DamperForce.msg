# Force of each MR damper, from the current driver (coil dynamics + damper model)
# back to the rig.

# Stamp: simulation time of the step this force answers.
std_msgs/Header header

# run_id of the RigSensors message this force answers; rig_sim rejects any other.
uint64 run_id

# Control step whose damper kinematics this force was computed from. rig_sim
# applies it during the following step (one control period of transport delay).
uint64 answers_step_index

# Names of the MR dampers, in the order of force and coil_current.
string[] damper_names

# Damper force [N]; positive resists positive stroke rate (a passive damper
# gives force = damping * stroke_rate). The carbody receives -force, the bogie +force.
float64[] force

# Actual coil current of each damper after the coil dynamics [A].
float64[] coil_current

# True while the driver's watchdog holds the coils at 0 A (passive-off) because no
# valid command has come for watchdog_timeout_s: rig_sim reports the controller as
# silent on /diagnostics. A substitute driver must set it the same way.
bool watchdog_active

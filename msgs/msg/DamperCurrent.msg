# Current command from the damper controller to the MR damper current driver.

# Stamp: simulation time of the sensor reading this command answers.
std_msgs/Header header

# run_id of the RigSensors message this command answers.
uint64 run_id

# Control step of the RigSensors message this command answers.
uint64 answers_step_index

# Control mode that produced the command: one of passive_off, passive_on, constant,
# skyhook, groundhook, hybrid, alone or with its variant /on_off or /continuous,
# e.g. hybrid/on_off (damper_ctrl always sends strategy/variant). current_driver
# rejects any other string (counted as commands_rejected_mode on /diagnostics).
string mode

# Names of the MR dampers, in the order of current.
string[] damper_names

# Commanded coil current per damper [A], in [0, max current of the driver].
float64[] current

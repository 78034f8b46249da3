"""The damper core: MR damper models, current driver and semi-active control laws, and
their stations. Imports only rig_common; never rig_sim or anything above."""

"""The rig's physics core: vehicle model, contact, excitation, time stepping, stability
and the rig station. Imports only rig_common; never damper_ctrl or anything above."""

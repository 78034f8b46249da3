"""The version of the hardware-in-the-loop contract (docs/hil.md) this code speaks.

rig_sim states it as its read-only parameter ``contract_version``: a substitute node
reads it (``ros2 param get /rig/rig_sim contract_version``) and refuses a version it
does not know. Raised on any change a substitute must follow (a message field it must
fill, a rule of the handshake, a QoS).
"""

CONTRACT_VERSION = 1

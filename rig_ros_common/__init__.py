"""The nodes' shared ROS runtime: parameter declaration from specs, QoS, diagnostics,
message conversion, CDR readers and the loop's peer bookkeeping. Above the cores and the
loop engine, below the nodes (rig_sim.node, damper_ctrl.nodes)."""

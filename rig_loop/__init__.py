"""The loop engine: the three stations composed without ROS (direct mode), batched on the
fused kernels (ensemble). Above the two cores, below the ROS runtime and the studies."""

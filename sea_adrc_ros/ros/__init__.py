"""The ROS contract: topic names, QoS, message <-> number conversions, stamps."""

"""
sea_adrc_ros: series elastic actuator control with active disturbance rejection (ROS 2 Jazzy).

Layers (data flow one way, measurements in, torque out):

- :mod:`sea_adrc_ros.core` -- numpy/scipy/control only, never rclpy: SEA model, plant stepping,
  extended state observers, control laws, controllers, offline runner and metrics.
- :mod:`sea_adrc_ros.nodes` -- thin rclpy nodes (plant, controller, setpoint, recorder, replay).
- :mod:`sea_adrc_ros.bag` -- rosbag2-compatible MCAP writing, reading and replay.
"""

__version__ = '0.1.0'

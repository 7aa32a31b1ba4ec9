"""
rosbag2-compatible (ROS 2 Jazzy, MCAP storage) recording, reading and replay.

- :mod:`~sea_adrc_ros.bag.writer` -- :class:`BagWriter`, serialized CDR in, ``.mcap`` out.
- :mod:`~sea_adrc_ros.bag.reader` -- :class:`BagReader` (also truncated files), :func:`recover`.
- :mod:`~sea_adrc_ros.bag.msgdefs` -- ``ros2msg`` schema text from the installed ``.msg`` files.
- :mod:`~sea_adrc_ros.bag.qos_yaml` -- rosbag2's QoS YAML and its QoS adaptation rules.
- :mod:`~sea_adrc_ros.bag.schedule` -- replay timing (pure).
- :mod:`~sea_adrc_ros.bag.cli` (``sea_bag``) and :mod:`~sea_adrc_ros.tools.replay_cli`
  (``sea_replay``).

The writer, reader, msgdefs, qos_yaml and schedule modules do not import rclpy.
"""

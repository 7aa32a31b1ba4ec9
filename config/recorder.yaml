# Recorder node parameters (sea_adrc_ros.nodes.recorder_node). Load with
#   recorder_node --ros-args --params-file config/recorder.yaml -p output:=run.mcap
/**:
  ros__parameters:
    # The package's topics (docs/ros.md, Topics); relative names resolve in the recorder's
    # namespace. ['all'] records every non-hidden topic seen on the graph.
    topics:
      - motor/joint_state
      - load/joint_state
      - setpoint
      - motor/torque_command
      - controller/estimates
      - plant/true_state
      - /clock
      - /diagnostics
      - controller/configuration   # latched: which controller, rate and model ran
      - plant/configuration        # latched: which plant, torques and noise (simulation)
      - emergency_stop             # latched: every stop and release
    output: ''             # *.mcap file or bag folder; '' = sea_<date>.mcap in the cwd
    compression: zstd      # zstd | lz4 | none (chunk compression)
    chunk_size: 1048576    # [bytes] uncompressed chunk size
    qos_depth: 1000        # [messages] keep-last depth of each recorder subscription
    drain_period: 0.005    # [s] take-and-write period (steady clock)
    discovery_period: 0.1  # [s] graph poll for topics that appear later (steady clock)
    flush_period: 1.0      # [s] finish a chunk at least this often (bounds SIGKILL loss)
    max_batch: 100000      # [messages] taken per drain before yielding the executor

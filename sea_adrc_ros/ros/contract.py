"""
The topic contract: every topic name of the package, in one place (docs/ros.md, "Topics").

Names are relative (remappable, resolved in the node's namespace) unless they start with
``/``. Nodes, the run logger, the bag loader and the recorder's default list use these
constants; the message types and QoS of each are in docs/ros.md and :mod:`.qos`.
"""
import importlib

__all__ = ['MOTOR_STATE', 'LOAD_STATE', 'SETPOINT', 'TORQUE_COMMAND', 'FORWARD_COMMAND',
           'ESTIMATES', 'CONTROLLER_CONFIGURATION', 'TRUE_STATE', 'PLANT_CONFIGURATION',
           'CLOCK', 'DIAGNOSTICS', 'EMERGENCY_STOP', 'PACKAGE_TOPICS', 'JOINT_STATES',
           'SETPOINTS', 'TORQUE_COMMANDS', 'EFFORT_COMMANDS', 'MULTI_ACTUATOR_TOPICS',
           'message_class']

MOTOR_STATE = 'motor/joint_state'          # sensor_msgs/JointState, plant/driver -> controller
LOAD_STATE = 'load/joint_state'            # sensor_msgs/JointState, plant/driver -> controller
SETPOINT = 'setpoint'                              # std_msgs/Float64, setpoint -> controller
TORQUE_COMMAND = 'motor/torque_command'    # sensor_msgs/JointState effort, controller -> plant
FORWARD_COMMAND = 'forward_command'                # std_msgs/Float64MultiArray (ros2_control)
ESTIMATES = 'controller/estimates'                 # sensor_msgs/JointState, named values
CONTROLLER_CONFIGURATION = 'controller/configuration'   # std_msgs/String JSON, latched
TRUE_STATE = 'plant/true_state'                    # sensor_msgs/JointState, named values (sim)
PLANT_CONFIGURATION = 'plant/configuration'        # std_msgs/String JSON, latched (sim)
CLOCK = '/clock'                                   # rosgraph_msgs/Clock (lockstep plant)
DIAGNOSTICS = '/diagnostics'                       # diagnostic_msgs/DiagnosticArray
EMERGENCY_STOP = 'emergency_stop'                  # std_msgs/Bool, latched; true = zero torque

PACKAGE_TOPICS = (MOTOR_STATE, LOAD_STATE, SETPOINT, TORQUE_COMMAND, ESTIMATES, TRUE_STATE,
                  CLOCK, DIAGNOSTICS, CONTROLLER_CONFIGURATION, PLANT_CONFIGURATION,
                  EMERGENCY_STOP)
"""What the recorder records by default (``config/recorder.yaml`` holds the same list)."""

# The K-actuator form (parameter ``actuators`` non-empty; docs/ros.md, "Many actuators"),
# ros2_control style: one message per period for all actuators.
JOINT_STATES = 'joint_states'        # sensor_msgs/JointState, motor and load joints of any SEAs
SETPOINTS = 'setpoints'              # std_msgs/Float64MultiArray in ``actuators`` order, latched
TORQUE_COMMANDS = 'torque_commands'  # sensor_msgs/JointState: name = motor joint, effort = tau
EFFORT_COMMANDS = 'effort_commands'  # std_msgs/Float64MultiArray in ``actuators`` order

MULTI_ACTUATOR_TOPICS = (JOINT_STATES, SETPOINTS, TORQUE_COMMANDS, EFFORT_COMMANDS, ESTIMATES,
                         TRUE_STATE, CLOCK, DIAGNOSTICS, CONTROLLER_CONFIGURATION,
                         PLANT_CONFIGURATION, EMERGENCY_STOP)
"""What a K-actuator run records (the recorder's ``topics`` for such a run)."""


def message_class(type_name):
    """
    Import the Python class of ``pkg/msg/Type``.

    Raises
    ------
    ValueError
        For a name that is not ``pkg/msg/Type``; ImportError/AttributeError if not installed.

    """
    parts = type_name.split('/')
    if len(parts) != 3 or not all(parts):
        raise ValueError(f'not a pkg/msg/Type name: {type_name!r}')
    return getattr(importlib.import_module(f'{parts[0]}.{parts[1]}'), parts[2])

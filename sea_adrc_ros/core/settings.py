"""
The one parameter table: every controller setting with its unit, range, default and meaning.

:data:`CONTROLLER_SETTINGS` defines what :class:`~sea_adrc_ros.core.config.ControllerConfig`
holds (its defaults and checks come from here), and everything else is generated from it:
the controller node's parameter descriptors, the bringup's node parameters, ``sea_reeval``'s
flags and the parameter tables of ``docs/ros.md`` (:func:`markdown_table`, checked by a test).
:data:`NODE_SETTINGS` are the controller node's own settings (timing, joints, topics), which
are not part of a controller's design.

A range is static: ``minimum``/``maximum`` (inclusive, or exclusive where ``exclusive`` says
so) and whether ``inf`` is allowed. The one dynamic rule, bandwidths below the Nyquist
frequency ``pi * rate``, is checked by ``ControllerConfig.validate`` for the settings marked
``below_nyquist`` and stated in their descriptions.

For ``K`` actuators an actuator-prefixed parameter (``hip.observer_bandwidth``) takes the
same :class:`Setting` (``nodes.parameters.declare_actuator_settings``).
"""
from dataclasses import dataclass
import math
import re
import sys
from typing import Callable, Optional, Tuple, Union

from .observers import FORMS
from .params import POSITIVE_FIELDS, SEA_FIELDS, SEA_UNITS, SeaParameters

__all__ = ['Setting', 'CONTROLLER_SETTINGS', 'NODE_SETTINGS', 'REALTIME_SETTINGS',
           'ACTUATORS_SETTING', 'MULTI_ACTUATOR_SETTINGS', 'ACTUATOR_NODE_SETTINGS',
           'ACTUATOR_NAME', 'check_actuator_names',
           'RECORDER_SETTINGS',
           'REPLAY_SETTINGS', 'PLANT_SETTINGS', 'SETPOINT_SETTINGS', 'check_values',
           'MODEL_PREFIX', 'setting',
           'markdown_table', 'SettingError', 'POSITIVE_MINIMUM', 'VARIANTS', 'PAPER_BANDWIDTHS',
           'EXCITATION_VARIANTS', 'ALL_VARIANTS', 'config_default']

MODEL_PREFIX = 'model.'
"""Parameter prefix of the controller's model fields (``model.I_L``)."""

POSITIVE_MINIMUM = sys.float_info.min
"""The descriptor's lower bound for a setting that must be ``> 0`` (2.2e-308)."""

VARIANTS = {
    'force': ('ladrc', 'model_eso', 'split_eso', 'dob', 'tdc'),
    'position': ('eladrc', 'gpio', 'gpio_steady', 'model_eso'),
}
"""The core's variant table: controller names per mode (their designs: ``variants``)."""

EXCITATION_VARIANTS = ('open_loop',)
"""Variants that are no feedback law, in both modes: ``open_loop`` sends the setpoint as the
motor torque [N m] (identification, docs/identification.md); not compared in scenarios."""

ALL_VARIANTS = {mode: names + EXCITATION_VARIANTS for mode, names in VARIANTS.items()}
"""Every variant a controller accepts per mode: :data:`VARIANTS` and the excitation ones."""

PAPER_BANDWIDTHS = {
    'force': {'observer_bandwidth': 40.0, 'control_bandwidth': 10.0},
    'position': {'observer_bandwidth': 40.0, 'control_bandwidth': 20.0},
}
"""The paper's §5 defaults [rad/s]."""

_VARIANTS, _PAPER = VARIANTS, PAPER_BANDWIDTHS
_APPLIES = {'': lambda mode, variant: True,
            'force mode': lambda mode, variant: mode == 'force',
            'force dob': lambda mode, variant: mode == 'force' and variant == 'dob',
            'force tdc': lambda mode, variant: mode == 'force' and variant == 'tdc'}


class SettingError(ValueError):
    """A setting's value is out of its range or of the wrong type (the message names it)."""


@dataclass(frozen=True)
class Setting:
    """
    One setting: its name, type, unit, default, range and meaning.

    Attributes
    ----------
    name : str
        Parameter name (ROS parameter, YAML key, CLI flag ``--name-with-dashes``).
    kind : {'float', 'int', 'str', 'bool', 'strings', 'floats', 'spec'}
        (``spec``: a number or a YAML/JSON profile string, dynamically typed)
    default : value or callable(mode) -> value
    unit : str
    description : str
    minimum, maximum : float, optional
        Inclusive bounds (``minimum`` exclusive when ``exclusive``).
    allow_inf : bool
        ``inf`` is a valid value (no limit).
    choices : tuple or callable(mode) -> tuple, optional
    read_only : bool
        Fixed at start (a node must be restarted to change it).
    field : str, optional
        The ``ControllerConfig`` field (``model.X`` for the model); None for node settings.
    below_nyquist : bool
        Must be below ``pi * rate`` [rad/s] (checked by ``ControllerConfig.validate``).
    used_by : str
        When it matters, for the docs ('' for always).
    node_default : value, optional
        What a ROS node declares when it differs from ``default``, the design (paper) value:
        the torque limits are finite on a node, to protect hardware, and unlimited in the core
        and the paper's scenarios (which set them explicitly).
    also_accepts : tuple
        Strings accepted beyond ``choices`` (``controller``: :data:`EXCITATION_VARIANTS`,
        which the paper's comparisons do not list).

    """

    name: str
    kind: str
    default: Union[object, Callable]
    unit: str = ''
    description: str = ''
    minimum: Optional[float] = None
    maximum: Optional[float] = None
    exclusive: bool = False
    allow_inf: bool = False
    choices: Union[None, Tuple, Callable] = None
    read_only: bool = False
    field: Optional[str] = None
    below_nyquist: bool = False
    used_by: str = ''
    node_default: object = None
    also_accepts: tuple = ()

    def applies(self, mode: str, variant: str) -> bool:
        """Whether this setting matters for ``variant`` in ``mode`` (see ``used_by``)."""
        return _APPLIES[self.used_by](mode, variant)

    def default_for(self, mode: str = 'force'):
        """Return the default value in ``mode``."""
        return self.default(mode) if callable(self.default) else self.default

    def node_default_for(self, mode: str = 'force'):
        """Return the value a node declares in ``mode`` (``node_default`` or the default)."""
        return self.default_for(mode) if self.node_default is None else self.node_default

    def choices_for(self, mode: str = 'force'):
        """Return the allowed values in ``mode`` (None: any value in range)."""
        return self.choices(mode) if callable(self.choices) else self.choices

    @property
    def descriptor_range(self):
        """``(from, to)`` for a parameter descriptor: the static range, inclusive."""
        lo = -math.inf if self.minimum is None else self.minimum
        if self.exclusive and lo == 0.0:
            lo = POSITIVE_MINIMUM
        hi = math.inf if self.maximum is None else self.maximum
        return lo, hi

    def check(self, value, mode: str = 'force'):
        """
        Raise :class:`SettingError` naming this setting if ``value`` is not valid here.

        Numbers: a real number (not a bool), not NaN, finite unless ``allow_inf``, within
        the range. Strings: one of the choices.
        """
        if self.kind == 'spec':
            return                      # parsed and checked by core.profiles
        if self.kind in ('strings', 'floats'):
            item = str if self.kind == 'strings' else (int, float)
            if not isinstance(value, (list, tuple)) or \
                    not all(isinstance(v, item) and not isinstance(v, bool) for v in value):
                raise SettingError(f'{self.name} must be a list of '
                                   f'{"strings" if item is str else "numbers"}, got {value!r}')
            return
        if self.kind == 'int' and (isinstance(value, bool) or not isinstance(value, int)):
            raise SettingError(f'{self.name} must be a whole number{self._range_text()}, '
                               f'got {value!r}')
        if self.kind in ('float', 'int'):
            if isinstance(value, bool) or not isinstance(value, (int, float)) \
                    or math.isnan(value):
                raise SettingError(f'{self.name} must be a number{self._range_text()}, '
                                   f'got {value!r}')
            if math.isinf(value) and not self.allow_inf:
                raise SettingError(f'{self.name} must be finite')
            lo, hi = self.minimum, self.maximum
            too_low = lo is not None and (value <= lo if self.exclusive else value < lo)
            if too_low or (hi is not None and value > hi):
                raise SettingError(f'{self.name} must be a number{self._range_text()}, '
                                   f'got {value!r}')
        elif self.kind == 'bool':
            if not isinstance(value, bool):
                raise SettingError(f'{self.name} must be true or false, got {value!r}')
        else:
            if not isinstance(value, str):
                raise SettingError(f'{self.name} must be a string, got {value!r}')
            choices = self.choices_for(mode)
            if choices is not None and value not in choices and value not in self.also_accepts:
                raise SettingError(f'{self.name} must be one of {list(choices)}, got {value!r}')

    def _range_text(self):
        if self.minimum is None and self.maximum is None:
            return ''
        if self.maximum is None:
            return f' {">" if self.exclusive else ">="} {self.minimum:g}'
        if self.minimum is None:
            return f' <= {self.maximum:g}'
        return f' in [{self.minimum:g}, {self.maximum:g}]'

    def range_text(self, mode: str = 'force') -> str:
        """Human-readable range for the docs and descriptors."""
        choices = self.choices_for(mode)
        if choices is not None:
            return ' \\| '.join(choices)
        if self.kind not in ('float', 'int'):
            return ''
        text = self._range_text().strip() or 'any'
        if self.allow_inf:
            text += ', .inf: none'
        if self.below_nyquist:
            text += ', < π·rate'
        return text


def _model_setting(name):
    positive = name in POSITIVE_FIELDS
    return Setting(MODEL_PREFIX + name, 'float', getattr(SeaParameters(), name), SEA_UNITS[name],
                   f"Controller's model: {name} (default Table 1; independent of the plant's)",
                   minimum=0.0, exclusive=positive, field=MODEL_PREFIX + name)


CONTROLLER_SETTINGS = (
    Setting('mode', 'str', 'force', '',
            "'force' (setpoint: spring torque tau_d [N m]) or 'position' (setpoint: load "
            'angle [rad])', choices=tuple(_VARIANTS), read_only=True, field='mode'),
    Setting('controller', 'str', lambda mode: _VARIANTS[mode][0], '',
            'Controller variant (changeable at runtime, bumpless); also open_loop: the setpoint '
            'is the motor torque [N m] (identification)',
            choices=lambda mode: _VARIANTS[mode], field='variant',
            also_accepts=EXCITATION_VARIANTS),
    Setting('rate', 'float', 1000.0, 'Hz',
            'Control rate; the design period is 1/rate. With trigger=measurement it must '
            'equal the measurement rate', minimum=1.0, maximum=100000.0, read_only=True,
            field='rate'),
    Setting('observer_bandwidth', 'float', lambda mode: _PAPER[mode]['observer_bandwidth'],
            'rad/s', 'ESO bandwidth omega_o: every observer pole at exp(-omega_o/rate) '
            '(paper: 40)', minimum=0.0, exclusive=True, below_nyquist=True,
            field='observer_bandwidth'),
    Setting('control_bandwidth', 'float', lambda mode: _PAPER[mode]['control_bandwidth'],
            'rad/s', 'Closed-loop bandwidth omega_c (paper: 10 in force, 20 in position mode)',
            minimum=0.0, exclusive=True, below_nyquist=True, field='control_bandwidth'),
    Setting('feedforward_cutoff', 'float', 200.0, 'rad/s',
            'Butterworth cutoff of the feedforward filter P_F (eq 46)', minimum=0.0,
            exclusive=True, below_nyquist=True, field='feedforward_cutoff',
            used_by='force mode'),
    Setting('q_filter_cutoff', 'float', 40.0, 'rad/s',
            'Q-filter cutoff of the disturbance observer', minimum=0.0, exclusive=True,
            below_nyquist=True, field='q_filter_cutoff', used_by='force dob'),
    Setting('tdc_inertia', 'float', SeaParameters().I_M, 'kg m^2',
            "Time-delay control's inertia Mbar: tau = tau(t-L) - Mbar theta_M''(t-L) + Mbar u0, "
            "L = 1/rate; stable only below about (2 - 4 omega_c/rate) times the plant's I_M "
            "(default: Table 1's I_M)", minimum=0.0, exclusive=True, field='tdc_inertia',
            used_by='force tdc'),
    Setting('torque_limit', 'float', math.inf, 'N m',
            'Motor torque saturation |tau_m| <= limit. A node defaults to 1 N m (20 N m at '
            "the load through the Table 1 gearbox); the paper's runs stay below it except "
            'for the kick of a setpoint step (up to 9.4 N m, 1-2 periods), which it clips. '
            "Set your motor's rating", minimum=0.0,
            exclusive=True, allow_inf=True, field='torque_limit', node_default=1.0),
    Setting('torque_rate_limit', 'float', math.inf, 'N m/s',
            'Largest torque change per second. A node defaults to 100 N m/s (0.1 N m per '
            "step at 1 kHz; the paper's runs stay below 40 N m/s in 99 % of their steps)",
            minimum=0.0, exclusive=True, allow_inf=True, field='torque_rate_limit',
            node_default=100.0),
    Setting('eso_form', 'str', 'current', '',
            "Discrete ESO form: 'current' (x[k|k], corrects with this sample) or 'predictor' "
            '(x[k|k-1])', choices=FORMS, field='eso_form'),
    Setting('torque_excitation', 'spec', '', 'N m',
            'Profile added to the torque of the controller before the limits, on the time since '
            'the controller started (steps x period), e.g. "{type: multisine, amplitude: '
            '0.02, f_min: 0.5, f_max: 50, lines: 100, period: 20}"; types as load_torque '
            'plus chirp|multisine|prbs; empty = none (identification in closed loop)',
            field='torque_excitation'),
) + tuple(_model_setting(f) for f in SEA_FIELDS)
"""Every setting of a controller's design (``ControllerConfig``), in table order."""

NODE_SETTINGS = (
    Setting('motor_joint', 'str', 'motor_joint', '',
            'Name of the motor joint in motor/joint_state (and of the command)',
            read_only=True),
    Setting('load_joint', 'str', 'load_joint', '', 'Name of the load joint in load/joint_state',
            read_only=True),
    Setting('trigger', 'str', 'measurement', '',
            "'measurement': one command per motor/load pair with matching stamps; 'timer': a "
            'steady-clock timer at rate, holding the latest measurements',
            choices=('measurement', 'timer'), read_only=True),
    Setting('stamp_tolerance', 'float', 0.0, 's',
            'Largest stamp difference between a motor and a load sample of one pair; must be '
            'smaller than time_jump_threshold and than measurement_timeout (refused otherwise)',
            minimum=0.0, maximum=1.0),
    Setting('measurement_timeout', 'float', 0.05, 's',
            'Wall time without a fresh measurement pair before commanding zero torque '
            '(ERROR diagnostic); must be larger than stamp_tolerance', minimum=1e-3,
            maximum=60.0),
    Setting('publish_estimates', 'bool', True, '',
            'Publish controller/estimates (named ESO estimates, setpoint, torque)',
            read_only=True),
    Setting('forward_command', 'bool', False, '',
            'Also publish std_msgs/Float64MultiArray on forward_command (ros2_control forward '
            'command controller)', read_only=True),
    Setting('diagnostics_period', 'float', 1.0, 's', 'Period of /diagnostics (wall time)',
            minimum=0.01, maximum=60.0, read_only=True),
    Setting('autostart', 'bool', True, '',
            'Configure and activate the lifecycle node at start (false: wait for the '
            'lifecycle services)', read_only=True),
    Setting('soft_engage', 'bool', True, '',
            'On activation (and after a time reset) start the observer from the measured pair '
            '(and velocities, if sent) and ramp the torque in over engage_ramp_time; false: '
            "start from the zero state at full torque, as the paper's simulations do "
            '(sea_bringup, to equal the offline runner)'),
    Setting('engage_ramp_time', 'float', lambda mode: {'force': 0.1, 'position': 0.75}[mode],
            's', 'Soft engage: on activation (and after a time reset) the observer starts from '
            'the measured pair and the torque ramps in from 0 over this time. Against a moving '
            'load the first 0.25 s then peak at <= 0.13x (force, 0.1 s) and <= 2.6x (position, '
            '0.75 s) the steady RMS torque (docs/controllers.md)', minimum=0.0, maximum=10.0),
    Setting('stop_ramp_time', 'float', 0.2, 's',
            'Deactivation ramps the torque to 0 over this time, then answers every pair with '
            'zero torque', minimum=0.0, maximum=10.0),
    Setting('time_jump_threshold', 'float', 0.1, 's',
            'A measurement stamp this far behind the last answered one is a time reset (driver '
            'restart, looping replay): WARN, observer re-initialised, soft engage; a smaller '
            'step back is an old sample, rejected; must be larger than stamp_tolerance',
            minimum=1e-3, maximum=3600.0),
)
"""The controller node's own settings (not part of a controller's design)."""

REALTIME_SETTINGS = (
    Setting('realtime_priority', 'int', 0, '',
            'SCHED_FIFO priority of the process (1-99; 0: leave the scheduler alone). Needs '
            'root or CAP_SYS_NICE / an rtprio limit; a refusal is a WARN', minimum=0,
            maximum=99, read_only=True),
    Setting('lock_memory', 'bool', False, '',
            'mlockall(MCL_CURRENT | MCL_FUTURE): no page faults in the loop (needs a memlock '
            'limit); a refusal is a WARN', read_only=True),
    Setting('cpu_affinity', 'spec', '', '',
            "CPUs the process may run on: a number, a list [0, 2] or a string '0,2-3' "
            '(empty: any); a refusal is a WARN', read_only=True),
    Setting('gc_control', 'bool', True, '',
            'Freeze the objects built at start (gc.freeze) and run the garbage collector only '
            'at the diagnostics tick, never inside a measurement callback', read_only=True),
)
"""Real-time options of the controller and plant nodes (like ros2_control's realtime_tools)."""

RECORDER_SETTINGS = (
    Setting('topics', 'strings', [], '',
            "Topics to record (relative names resolve in the node's namespace); ['all'] "
            'records every non-hidden topic (default: the package topics)', read_only=True),
    Setting('output', 'str', '', '',
            "Output *.mcap file or bag folder; '' = sea_<date>.mcap", read_only=True),
    Setting('compression', 'str', 'zstd', '', 'Chunk compression',
            choices=('lz4', 'none', 'zstd'), read_only=True),
    Setting('chunk_size', 'int', 1 << 20, 'bytes', 'Uncompressed chunk size',
            minimum=1024, maximum=1 << 30, read_only=True),
    Setting('qos_depth', 'int', 1000, 'messages', 'Keep-last depth of each subscription',
            minimum=1, maximum=100000, read_only=True),
    Setting('drain_period', 'float', 0.005, 's',
            'Period of taking and writing the received messages (steady clock)', minimum=0.0,
            exclusive=True, maximum=10.0, read_only=True),
    Setting('discovery_period', 'float', 0.1, 's',
            'Graph poll period for topics appearing later (steady clock)', minimum=0.0,
            exclusive=True, maximum=60.0, read_only=True),
    Setting('flush_period', 'float', 1.0, 's',
            'Finish an open chunk older than this (bounds the loss on SIGKILL)', minimum=0.0,
            exclusive=True, maximum=3600.0, read_only=True),
    Setting('max_batch', 'int', 100000, 'messages', 'Most messages taken per drain',
            minimum=1, maximum=10 ** 7, read_only=True),
)
"""The recorder node's settings."""

REPLAY_SETTINGS = (
    Setting('bag', 'str', '', '', 'Bag to play: *.mcap file or bag folder (required)',
            read_only=True),
    Setting('rate', 'float', 1.0, '', 'Playback speed factor (2.0 = twice as fast)',
            minimum=0.0, exclusive=True, maximum=1000.0, read_only=True),
    Setting('topics', 'strings', [''], '', 'Recorded topics to play; empty = all',
            read_only=True),
    Setting('remap', 'strings', [''], '', 'old:=new topic remappings', read_only=True),
    Setting('start_offset', 'float', 0.0, 's', 'Skip this much of the bag from its start',
            minimum=0.0, read_only=True),
    Setting('loop', 'bool', False, '', 'Play the bag again and again', read_only=True),
    Setting('publish_clock', 'bool', False, '',
            'Publish /clock with the log time of each message', read_only=True),
    Setting('qos_depth', 'int', 100, 'messages', 'Keep-last depth of the replay publishers',
            minimum=1, maximum=100000, read_only=True),
    Setting('wait_for_subscribers', 'float', 0.0, 's',
            'Wait up to this long for a subscriber on every topic', minimum=0.0,
            maximum=3600.0, read_only=True),
)
"""The replay node's settings."""


PLANT_SETTINGS = (
    Setting('timing', 'str', 'lockstep', '',
            "'lockstep' (plant owns time, waits for each command) or 'realtime' (steady-clock "
            'timer, zero-order hold)', choices=('lockstep', 'realtime'), read_only=True),
    Setting('rate', 'float', next(s.default for s in CONTROLLER_SETTINGS if s.name == 'rate'),
            'Hz', 'Simulation / sampling rate', minimum=1.0, maximum=100000.0,
            read_only=True),                                   # default: the control rate
    Setting('duration', 'float', 0.0, 's',
            'Lockstep: stop after this simulated time (0: run until shut down)', minimum=0.0,
            maximum=1.0e6, read_only=True),
    Setting('motor_joint', 'str', 'motor_joint', '',
            'Joint name of the motor (motor side of the gearbox)', read_only=True),
    Setting('load_joint', 'str', 'load_joint', '', 'Joint name of the load', read_only=True),
    Setting('load_torque', 'spec', '', 'N m',
            'External load torque tau_L(t): a number or a YAML/JSON profile such as '
            '"{type: step, time: 1.0, final: 0.1}"; types constant|step|sine|piecewise|'
            'chirp|multisine|prbs, a list is a sum; empty = none', read_only=True),
    Setting('motor_torque', 'spec', '', 'N m',
            'External disturbance torque on the motor shaft; same format as load_torque',
            read_only=True),
    Setting('coulomb_friction', 'float', 0.0, 'N m',
            'Coulomb friction on the motor shaft (Karnopp model; not in the model of the '
            'controllers): an unmodelled effect for identification tests', minimum=0.0,
            read_only=True),
    Setting('command_delay', 'float', 0.0, 's',
            'Transport delay of the motor torque command (0: none)', minimum=0.0,
            maximum=1.0, read_only=True),
    Setting('noise_std_deg', 'floats', [0.0, 0.0], 'deg',
            'Measurement noise standard deviation on [motor, load] angles', read_only=True),
    Setting('seed', 'int', 0, '', 'Noise seed (-1: nondeterministic)', minimum=-1,
            maximum=2 ** 31 - 1, read_only=True),
    Setting('initial_state', 'floats', [0.0, 0.0, 0.0, 0.0], '',
            'Initial state [theta_m rad, theta_l rad, omega_m rad/s, omega_l rad/s]',
            read_only=True),
    Setting('lockstep_timeout', 'float', 5.0, 's',
            'Lockstep: error if no command answers a sample within this wall time',
            minimum=0.01, maximum=3600.0),
    Setting('republish_after', 'float', 0.5, 's',
            'Lockstep: publish an unanswered sample once more after this wall time',
            minimum=0.001, maximum=3600.0),
    Setting('startup_timeout', 'float', 30.0, 's',
            'Lockstep: wall time to wait for the first command (sample 0 is re-published every '
            'republish_after meanwhile)', minimum=0.1, maximum=3600.0),
    Setting('autostart', 'bool', True, '',
            'Lockstep: publish sample 0 as soon as a controller is connected (else wait for '
            'start())', read_only=True),
    Setting('publish_clock', 'bool', True, '', 'Lockstep: publish /clock', read_only=True),
    Setting('diagnostics_period', 'float', 1.0, 's',
            "Period of the plant's /diagnostics status (wall time)", minimum=0.01,
            maximum=60.0, read_only=True),
    Setting('publish_truth', 'bool', True, '',
            'Publish plant/true_state (true state and disturbances, named values)',
            read_only=True),
) + tuple(Setting('sea.' + f, 'float', getattr(SeaParameters(), f), SEA_UNITS[f],
                  f'True plant parameter {f} (default: paper Table 1)', minimum=0.0,
                  exclusive=f in POSITIVE_FIELDS, read_only=True) for f in SEA_FIELDS)
"""The simulated plant node's settings (its SEA fields range like the controller's model)."""

ACTUATORS_SETTING = Setting(
    'actuators', 'strings', [], '',
    'Names of the actuators this node handles (K form: joint_states, setpoints, '
    'torque_commands, effort_commands; per-actuator settings <name>.<setting>); empty: one '
    'actuator on the single-actuator topics', read_only=True)
"""Declared by the controller and plant nodes before anything else: it chooses their form."""

ACTUATOR_NAME = re.compile(r'[A-Za-z][A-Za-z0-9_]*')
"""An actuator name: a valid ROS parameter name fragment (``hip.mode``, ``hip_motor``)."""


def check_actuator_names(names) -> tuple:
    """
    Return ``names`` as a tuple if they are valid, distinct actuator names.

    Raises
    ------
    SettingError
        For a name that cannot prefix a ROS parameter (letters, digits and ``_``, starting
        with a letter) or a name given more than once.

    """
    names = tuple(names)
    for name in names:
        if not isinstance(name, str) or not ACTUATOR_NAME.fullmatch(name):
            raise SettingError(f'actuators: {name!r} is not a valid actuator name (letters, '
                               'digits and _, starting with a letter)')
    repeated = sorted({n for n in names if names.count(n) > 1})
    if repeated:
        raise SettingError(f'actuators: {", ".join(repeated)} given more than once')
    return names


MULTI_ACTUATOR_SETTINGS = (
    ACTUATORS_SETTING,
    Setting('stop_all_on_fault', 'bool', True, '',
            'K form: a fault of one actuator (stale measurements, a non-finite output) zeroes '
            "every actuator's torque until all are fresh again, then each soft-engages; false: "
            'only the faulty one is zeroed', read_only=True),
)
"""The K-actuator controller node's own settings (docs/ros.md, "Many actuators")."""

ACTUATOR_NODE_SETTINGS = ('motor_joint', 'load_joint')
"""Node settings that are per actuator in the K form (``<name>.motor_joint``, ...)."""

SETPOINT_SETTINGS = (
    Setting('profile', 'spec', '0.0', 'N m | rad',
            'Setpoint profile: a number, or YAML/JSON such as "{type: step, time: 1.0, final: '
            '0.1}"; types constant|step|sine|piecewise, a list is a sum; tau_d in force mode, '
            'the load angle in position mode'),
    Setting('rate', 'float', 100.0, 'Hz',
            'Publication rate on the node clock; with sync_to_clock the sample rate',
            minimum=0.1, maximum=10000.0, read_only=True),
    Setting('sync_to_clock', 'bool', False, '',
            'Publish on each /clock message (only on change) instead of a timer', read_only=True),
    Setting('lookahead_steps', 'int', 0, '',
            'With sync_to_clock: publish the value of sample k + lookahead_steps on /clock = '
            't_k (samples of 1/rate s)', minimum=0, maximum=1000),
)
"""The setpoint node's settings."""


def check_values(settings, values: dict, mode: str = 'force'):
    """Check ``values`` (``{name: value}``) against ``settings``; the first bad one raises."""
    for s in settings:
        if s.name in values:
            s.check(values[s.name], mode)


_BY_NAME = {s.name: s for s in CONTROLLER_SETTINGS + NODE_SETTINGS + REALTIME_SETTINGS
            + MULTI_ACTUATOR_SETTINGS}
_BY_FIELD = {s.field: s for s in CONTROLLER_SETTINGS}


def setting(name: str) -> Setting:
    """Return the setting called ``name`` (parameter name or ``ControllerConfig`` field)."""
    if name in _BY_NAME:
        return _BY_NAME[name]
    if name in _BY_FIELD:
        return _BY_FIELD[name]
    raise KeyError(f'no setting {name!r}; known: {sorted(_BY_NAME)}')


def config_default(field: str, mode: str = 'force'):
    """Return the default in ``mode`` of a ``ControllerConfig`` field (``rate``, ``model.N``)."""
    return _BY_FIELD[field].default_for(mode)


def markdown_table(settings, mode: str = 'force') -> str:
    """Return the docs' table of ``settings``: name, default, unit, range, read-only, use."""
    rows = ['| parameter | default | unit | range | read-only | description |',
            '|---|---|---|---|---|---|']
    for s in settings:
        default = s.default_for(mode)
        if s.node_default is not None:
            default = f'{s.node_default!s} (node); .inf (core, scenarios)'
        elif callable(s.default):
            default = ' / '.join(f'{s.default_for(m)!s} ({m})' for m in _VARIANTS)
        elif isinstance(default, float) and math.isinf(default):
            default = '.inf'
        elif isinstance(default, bool):
            default = str(default).lower()
        description = (s.description + (f' ({s.used_by})' if s.used_by else '')
                       ).replace('|', '\\|')
        choices = s.range_text(mode) if not callable(s.choices) else \
            '; '.join(f'{m}: ' + ' \\| '.join(s.choices_for(m)) for m in _VARIANTS)
        rows.append(f'| `{s.name}` | {default} | {s.unit or "–"} | {choices or "–"} | '
                    f'{"yes" if s.read_only else "no"} | {description} |')
    return '\n'.join(rows)


_DOC_TABLES = {'controller': CONTROLLER_SETTINGS, 'node': NODE_SETTINGS,
               'realtime': REALTIME_SETTINGS, 'multi_actuator': MULTI_ACTUATOR_SETTINGS,
               'recorder': RECORDER_SETTINGS, 'replay': REPLAY_SETTINGS,
               'plant': PLANT_SETTINGS, 'setpoint': SETPOINT_SETTINGS}


def render_docs(text: str) -> str:
    """
    Return ``text`` with every generated table block rewritten from the table.

    A block is ``<!-- settings: controller -->`` (or ``node``) up to ``<!-- /settings -->``.
    """
    out, rest = [], text
    while '<!-- settings: ' in rest:
        head, _, tail = rest.partition('<!-- settings: ')
        name, _, tail = tail.partition(' -->')
        _, end, tail = tail.partition('<!-- /settings -->')
        if not end or name not in _DOC_TABLES:
            raise ValueError(f'bad generated-table block {name!r}')
        out += [head, f'<!-- settings: {name} -->\n', markdown_table(_DOC_TABLES[name]),
                '\n<!-- /settings -->']
        rest = tail
    return ''.join(out) + rest


def main(argv=None):
    """Rewrite the generated parameter tables of the given markdown files in place."""
    import sys as _sys
    paths = (argv if argv is not None else _sys.argv[1:]) or ['docs/ros.md']
    for path in paths:
        with open(path) as stream:
            text = stream.read()
        with open(path, 'w') as stream:
            stream.write(render_docs(text))
        print(f'updated {path}')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())

"""
Scenario files: one paper case (plant, disturbances, setpoint, controllers) in YAML.

Every bad file ends in :class:`~sea_adrc_ros.core.errors.InputError` naming the file and the
key (docs/errors.md): unreadable or malformed YAML, a wrong type, an unknown key (with the
closest known one), a run larger than :data:`MAX_STEPS`.
"""
from dataclasses import dataclass, field, fields, replace
import difflib
import json
import math
from pathlib import Path
from typing import Optional

import yaml

from .config import ControllerConfig
from .design import DesignError
from .errors import InputError
from .params import SeaParameters
from .profiles import profile_from_spec
from .settings import ALL_VARIANTS
from .settings import VARIANTS

__all__ = ['BYTES_PER_STEP', 'MAX_STEPS', 'Scenario', 'SCENARIO_KEYS', 'check_run_size',
           'load_scenario', 'scenario_from_dict', 'read_scenario_yaml', 'shared_timing',
           'unknown_keys_message', 'MULTI_ACTUATOR_KEY']

MULTI_ACTUATOR_KEY = 'actuators'
"""The top-level key of a K-actuator scenario file (:mod:`sea_adrc_ros.core.multi`)."""

MAX_STEPS = 10_000_000
"""Most control steps of one run (e.g. 1000 s at 10 kHz): larger runs are refused up front."""

BYTES_PER_STEP = 8 * (13 + 10) + 8 * 13
"""Memory [bytes] a run keeps per step, offline: 13 record columns and up to 10 estimates
(float64) while running, the 13 columns again in the run record (an estimate for the
size check's message; the ROS run logger holds several times more)."""

_CONTROLLER_FIELDS = {f.name: f for f in fields(ControllerConfig)
                      if f.name not in ('mode', 'variant', 'rate', 'model')}

SCENARIO_KEYS = {
    'name': 'scenario name',
    'description': 'what the case shows, and the paper figure',
    'mode': 'force | position',
    'duration': 'simulated time [s]',
    'rate': 'control rate [Hz]',
    'seed': 'noise seed',
    'plant': 'overrides of Table 1 for the simulated plant',
    'controller_model': "overrides of the plant's parameters for the controllers' model",
    'controller': 'ControllerConfig settings (bandwidths, limits, eso_form)',
    'setpoint': 'profile spec: tau_d [N m] or load-angle reference [rad]',
    'load_torque': 'profile spec of the external load torque [N m]',
    'motor_torque': 'profile spec of an external motor-side torque [N m]',
    'noise_std_deg': '[motor, load] measurement noise std [deg]',
    'plant_coulomb_friction': "Coulomb friction on the plant's motor [N m] (not in the model)",
    'plant_command_delay': 'transport delay of the torque command on the plant [s]',
    'initial_state': '[theta_m, theta_l, omega_m, omega_l]',
    'controllers': 'controller variants compared',
}


@dataclass
class Scenario:
    """A closed-loop case. ``controller_config(variant)`` gives each controller's config."""

    name: str
    mode: str
    duration: float
    rate: float = 1000.0
    seed: int = 0
    description: str = ''
    plant: SeaParameters = field(default_factory=SeaParameters)
    controller_model: SeaParameters = field(default_factory=SeaParameters)
    controller: dict = field(default_factory=dict)
    setpoint: object = None
    load_torque: object = None
    motor_torque: object = None
    noise_std_deg: tuple = (0.0, 0.0)
    coulomb_friction: float = 0.0
    command_delay: float = 0.0
    initial_state: tuple = (0.0, 0.0, 0.0, 0.0)
    controllers: tuple = ()
    source: Optional[str] = None

    @property
    def steps(self):
        """Return the number of control steps."""
        return int(round(self.duration * self.rate))

    def controller_config(self, variant, rate=None) -> ControllerConfig:
        """Return the :class:`ControllerConfig` of ``variant`` in this scenario."""
        settings = dict(self.controller)
        settings.update(variant=variant, model=self.controller_model,
                        rate=float(rate or self.rate))
        return ControllerConfig.default(self.mode, **settings)

    def plant_options(self) -> dict:
        """
        Return the keyword arguments of :class:`~sea_adrc_ros.core.plant.SeaPlant`.

        Beyond the parameters and ``dt``: torques, noise, seed, initial state, friction and
        delay (``SeaPlant(scenario.plant, dt, **scenario.plant_options())``).
        """
        return {'load_torque': self.load_torque, 'motor_torque': self.motor_torque,
                'noise_std_deg': self.noise_std_deg, 'seed': self.seed,
                'x0': self.initial_state, 'coulomb_friction': self.coulomb_friction,
                'command_delay': self.command_delay}

    def disturbance_events(self) -> tuple:
        """Return the times [s] where an external torque profile steps or starts."""
        events = set(profile_from_spec(self.load_torque).breakpoints()) \
            | set(profile_from_spec(self.motor_torque).breakpoints())
        return tuple(sorted(float(e) for e in events))

    def with_rate(self, rate):
        """
        Return a copy at another control rate [Hz].

        Raises
        ------
        InputError
            If the rate is not a finite number > 0, or the run would exceed
            :data:`MAX_STEPS`.

        """
        rate = _positive('rate', rate, 'Hz')
        check_run_size(self.duration, rate)
        return replace(self, rate=rate)

    def with_duration(self, duration):
        """Return a copy with another simulated time [s] (checked like :meth:`with_rate`)."""
        duration = _positive('duration', duration, 's')
        check_run_size(duration, self.rate)
        return replace(self, duration=duration)


def _size_text(n_bytes):
    for unit in ('B', 'KiB', 'MiB', 'GiB', 'TiB', 'PiB'):
        if n_bytes < 1024 or unit == 'PiB':
            return f'{n_bytes:.3g} {unit}'
        n_bytes /= 1024
    return f'{n_bytes:.3g} EiB'


def check_run_size(duration, rate):
    """
    Refuse a run of more than :data:`MAX_STEPS` steps before anything is allocated.

    Parameters
    ----------
    duration : float
        Simulated time [s].
    rate : float
        Control rate [Hz].

    Returns
    -------
    int
        The number of steps, ``round(duration * rate)``.

    Raises
    ------
    InputError
        If the run has more steps than :data:`MAX_STEPS`; the message gives the memory it
        would take (:data:`BYTES_PER_STEP` per step).

    """
    steps = float(duration) * float(rate)
    if not steps <= MAX_STEPS:
        raise InputError(
            f'{duration:g} s at {rate:g} Hz is {steps:.3g} steps, more than the limit of '
            f'{MAX_STEPS:.0e} steps per run (it would need about '
            f'{_size_text(steps * BYTES_PER_STEP)} of memory); lower the rate or the duration')
    return int(round(steps))


def _is_number(value):
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _positive(key, value, unit):
    number = value
    if isinstance(value, str):   # YAML 1.1 reads 1e12 (no dot) as a string
        try:
            number = float(value)
        except ValueError:
            pass
    if not _is_number(number):
        raise InputError(f'scenario {key} must be a number > 0 {unit}, got {value!r:.80}')
    if not (math.isfinite(number) and number > 0):
        finite = '' if math.isfinite(number) else ' (it must be finite)'
        raise InputError(f'scenario {key} must be > 0 {unit}, got {float(number)}{finite}')
    return float(number)


def _non_negative(key, value, unit):
    if not _is_number(value) or not (math.isfinite(value) and value >= 0):
        raise InputError(f'scenario {key} must be a finite number >= 0 {unit}, '
                         f'got {value!r:.80}')
    return float(value)


def _numbers(key, value, count, what):
    if not value:   # absent, null or []: the default
        return (0.0,) * count
    if isinstance(value, (list, tuple)) and len(value) != count:
        raise InputError('noise_std_deg needs 2 values, initial_state 4')
    if not isinstance(value, (list, tuple)) or \
            not all(_is_number(v) and math.isfinite(v) for v in value):
        raise InputError(f'{key} must be a list of {count} finite numbers {what}, '
                         f'got {value!r:.80}')
    return tuple(float(v) for v in value)


def _integer(key, value, low, high):
    number = value
    if isinstance(value, str) and value.strip().lstrip('+-').isdigit():
        number = int(value)
    if isinstance(number, bool) or not isinstance(number, int) or not low <= number < high:
        raise InputError(f'scenario {key} must be an integer in [{low}, {high}), '
                         f'got {value!r:.80}')
    return number


def _mapping(key, value):
    if value is None:
        return {}
    if not isinstance(value, dict) or not all(isinstance(k, str) for k in value):
        raise InputError(f'{key} must be a mapping of names to values, got {value!r:.80}')
    return value


def _unknown(what, names, known):
    hints = []
    for name in names:
        close = difflib.get_close_matches(str(name), known, n=1)
        if close:
            hints.append(f'{close[0]!r} for {name!r}')
    hint = f' (did you mean {", ".join(hints)}?)' if hints else ''
    return f'unknown {what}(s) {sorted(map(str, names))}; known: {sorted(known)}{hint}'


def _controller_settings(value):
    settings = dict(_mapping('controller', value))
    unknown = [k for k in settings if k not in _CONTROLLER_FIELDS]
    if unknown:
        raise InputError(_unknown('controller setting', unknown, list(_CONTROLLER_FIELDS)))
    for key, item in settings.items():
        if key == 'torque_excitation':
            if not isinstance(item, str):     # a profile spec written as YAML: keep its text
                settings[key] = json.dumps(item)
            continue
        if isinstance(_CONTROLLER_FIELDS[key].default, str):
            if not isinstance(item, str):
                raise InputError(f'controller {key} must be a string, got {item!r:.80}')
        elif not _is_number(item):
            raise InputError(f'controller {key} must be a number, got {item!r:.80}')
    return dict(settings)


def _sea(key, value, base=None):
    values = _mapping(key, value)
    try:
        return SeaParameters.from_mapping(values, base=base)
    except (TypeError, ValueError) as error:
        raise InputError(f'{key}: {error}') from None


def _controllers(mode, value):
    if value is None or value == []:
        return tuple(VARIANTS[mode])
    if isinstance(value, str):
        raise InputError(f'controllers must be a list such as [{value}], got the string '
                         f'{value!r}')
    if not isinstance(value, (list, tuple)) or not value or \
            not all(isinstance(v, str) for v in value):
        raise InputError(f'controllers must be a non-empty list of controller names, '
                         f'got {value!r:.80}')
    for variant in value:
        if variant not in ALL_VARIANTS[mode]:
            raise InputError(f'controller {variant!r} is not a {mode} controller; '
                             f'choose from {list(VARIANTS[mode])} (or open_loop)')
    return tuple(value)


def scenario_from_dict(data: dict, source=None) -> Scenario:
    """
    Validate a scenario mapping and build the :class:`Scenario`.

    Raises
    ------
    InputError
        Naming the offending key (and ``source`` if given) and what is wrong with it.

    """
    try:
        return _scenario_from_dict(data, source)
    except InputError as error:
        raise InputError(f'{source}: {error}' if source else str(error)) from None


def _scenario_from_dict(data, source):
    if not isinstance(data, dict):
        raise InputError('a scenario must be a mapping')
    unknown = [k for k in data if k not in SCENARIO_KEYS]
    if unknown:
        raise InputError(_unknown('scenario key', unknown, list(SCENARIO_KEYS)))
    for key in ('name', 'mode', 'duration'):
        if key not in data:
            raise InputError(f'scenario needs {key!r} ({SCENARIO_KEYS[key]})')
    name, mode = data['name'], data['mode']
    if not isinstance(name, (str, int)) or isinstance(name, bool) or not str(name).strip():
        raise InputError(f'name must be a non-empty string, got {name!r:.80}')
    if not isinstance(mode, str) or mode not in VARIANTS:
        raise InputError(f'scenario mode must be one of {sorted(VARIANTS)}, got {mode!r:.80}')
    duration = _positive('duration', data['duration'], 's')
    rate = _positive('rate', data.get('rate', 1000.0), 'Hz')
    check_run_size(duration, rate)
    seed = _integer('seed', data.get('seed', 0), 0, 2 ** 31)
    description = data.get('description', '')
    if isinstance(description, (list, dict)):
        raise InputError(f'scenario description must be text, got {description!r:.80}')
    plant = _sea('plant', data.get('plant'))
    model = _sea('controller_model', data.get('controller_model'), base=plant)
    controller = _controller_settings(data.get('controller'))
    controllers = _controllers(mode, data.get('controllers'))
    noise = _numbers('noise_std_deg', data.get('noise_std_deg'), 2, '[motor, load] in deg')
    if min(noise) < 0:
        raise InputError(f'noise_std_deg must be >= 0 deg, got {list(noise)}')
    friction = _non_negative('plant_coulomb_friction', data.get('plant_coulomb_friction', 0.0),
                             'N m')
    delay = _non_negative('plant_command_delay', data.get('plant_command_delay', 0.0), 's')
    x0 = _numbers('initial_state', data.get('initial_state'), 4,
                  '[theta_m rad, theta_l rad, omega_m rad/s, omega_l rad/s]')
    for key in ('setpoint', 'load_torque', 'motor_torque'):
        try:
            profile_from_spec(data.get(key))   # validate early
        except (TypeError, ValueError, KeyError) as error:
            raise InputError(f'{key}: {error}') from None
    scenario = Scenario(name=str(name), mode=mode, duration=duration, rate=rate, seed=seed,
                        description=str(description or ''),
                        plant=plant, controller_model=model, controller=controller,
                        setpoint=data.get('setpoint'), load_torque=data.get('load_torque'),
                        motor_torque=data.get('motor_torque'), noise_std_deg=noise,
                        coulomb_friction=friction, command_delay=delay, initial_state=x0,
                        controllers=controllers, source=source)
    for variant in controllers:
        try:
            scenario.controller_config(variant).validate()
        except (DesignError, TypeError, ValueError, ArithmeticError) as error:
            raise InputError(f'scenario {scenario.name}, controller {variant}: {error}') \
                from None
    return scenario


def read_scenario_yaml(path):
    """
    Read a scenario YAML file and return what it holds (any YAML value).

    Raises
    ------
    InputError
        If the file cannot be read or is not valid YAML; the message names the file (and the
        line for a YAML error).

    """
    path = Path(path)
    try:
        with path.open(encoding='utf-8') as stream:
            text = stream.read()
    except FileNotFoundError:
        raise InputError(f'{path}: no such scenario file') from None
    except IsADirectoryError:
        raise InputError(f'{path}: is a folder, not a scenario file') from None
    except OSError as error:
        raise InputError(f'{path}: cannot read: {error.strerror or error}') from None
    except UnicodeDecodeError:
        raise InputError(f'{path}: not a text file (not UTF-8)') from None
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as error:
        mark = getattr(error, 'problem_mark', None)
        where = f' at line {mark.line + 1}, column {mark.column + 1}' if mark else ''
        problem = getattr(error, 'problem', None) or 'invalid YAML'
        hint = ' (YAML does not allow tabs for indentation)' if "'\\t'" in str(error) else ''
        raise InputError(f'{path}: not valid YAML{where}: {problem}{hint}') from None


def load_scenario(path) -> Scenario:
    """
    Read a scenario YAML file (see ``config/scenarios/``).

    Raises
    ------
    InputError
        If the file cannot be read, is not valid YAML, or is not a valid scenario; the
        message names the file (and the line for a YAML error). A K-actuator file (a
        top-level ``actuators`` list) is refused with a message that says so: it is read by
        :func:`sea_adrc_ros.core.multi.load_multi_scenario`.

    """
    data = read_scenario_yaml(path)
    if isinstance(data, dict) and MULTI_ACTUATOR_KEY in data:
        blocks = data[MULTI_ACTUATOR_KEY]
        count = f'{len(blocks)} actuators' if isinstance(blocks, list) else 'actuators'
        raise InputError(f'{path}: a K-actuator scenario ({count} under {MULTI_ACTUATOR_KEY}:), '
                         'not a single-actuator one; read it with '
                         'core.multi.load_multi_scenario (sea_sim runs it)')
    return scenario_from_dict(data, source=str(path))


def shared_timing(duration, rate=1000.0):
    """
    Check the duration and rate a K-actuator scenario shares between its actuators.

    Parameters
    ----------
    duration : float
        Simulated time [s], > 0.
    rate : float
        Control rate [Hz], > 0.

    Returns
    -------
    (float, float)
        ``(duration, rate)`` as floats, checked like a single scenario's (and against
        :data:`MAX_STEPS`).

    Raises
    ------
    InputError
        If either is not a finite number > 0, or the run is too large.

    """
    duration = _positive('duration', duration, 's')
    rate = _positive('rate', rate, 'Hz')
    check_run_size(duration, rate)
    return duration, rate


def unknown_keys_message(what, names, known):
    """
    Return the message for unknown keys: the names, the known ones and the closest matches.

    Parameters
    ----------
    what : str
        What the keys are (``'scenario key'``).
    names : iterable of str
        The unknown keys.
    known : sequence of str
        The keys allowed there.

    Returns
    -------
    str
        ``unknown <what>(s) [...]; known: [...] (did you mean 'x' for 'y'?)``.

    """
    return _unknown(what, list(names), list(known))

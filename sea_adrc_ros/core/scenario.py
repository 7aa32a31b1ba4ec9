"""
Scenario files: one paper case (plant, disturbances, setpoint, controllers) in YAML.

One schema (:data:`SCHEMA`) and one reader (:func:`read_scenario`) for both forms: a
single-actuator file is the K = 1 case, its top level the one actuator's block (with a
``controllers`` list of compared variants); a K-actuator file has a top-level ``name``,
``description``, ``duration``, ``rate`` and ``actuators``, a list of blocks with a required
``name`` and the ``variant`` its controller runs (:mod:`sea_adrc_ros.core.scenario`). Defaults,
ranges and units come from the table in :mod:`sea_adrc_ros.core.settings`.

Every bad file ends in :class:`~sea_adrc_ros.core.errors.InputError` naming the file and the
key (docs/errors.md): unreadable or malformed YAML, a wrong type, an unknown key (with the
closest known one), a run larger than :data:`MAX_STEPS`.
"""
from dataclasses import dataclass, field, fields, replace
import difflib
import json
import math
from pathlib import Path
from typing import Optional, Tuple

import yaml

from .config import ControllerConfig
from .design import DesignError
from .errors import InputError
from .params import SeaParameters
from .profiles import profile_from_spec
from .settings import ACTUATOR_NAME, ALL_VARIANTS, PLANT_SETTINGS, setting, VARIANTS
from .yaml_loader import load_yaml

__all__ = ['BYTES_PER_STEP', 'MAX_STEPS', 'Scenario', 'SCENARIO_KEYS', 'check_run_size',
           'load_scenario', 'scenario_from_dict', 'read_scenario_yaml', 'shared_timing',
           'unknown_keys_message', 'MULTI_ACTUATOR_KEY', 'SCHEMA', 'MULTI_SCENARIO_KEYS',
           'ACTUATOR_KEYS', 'SHARED_KEYS', 'ActuatorCase', 'MultiScenario', 'read_scenario',
           'multi_scenario_from_dict', 'load_multi_scenario', 'load_any_scenario',
           'is_multi_actuator_file', 'default_variant', 'RATE']

MULTI_ACTUATOR_KEY = 'actuators'
"""The top-level key of a K-actuator scenario file (:mod:`sea_adrc_ros.core.scenario`)."""

MAX_STEPS = 10_000_000
"""Most control steps of one run (e.g. 1000 s at 10 kHz): larger runs are refused up front."""

BYTES_PER_STEP = 8 * (13 + 10) + 8 * 13
"""Memory [bytes] a run keeps per step, offline: 13 record columns and up to 10 estimates
(float64) while running, the 13 columns again in the run record (an estimate for the
size check's message; the ROS run logger holds several times more)."""

_CONTROLLER_FIELDS = {f.name: f for f in fields(ControllerConfig)
                      if f.name not in ('mode', 'variant', 'rate', 'model')}

_PLANT = {s.name: s for s in PLANT_SETTINGS}
RATE = setting('rate')
"""The control rate's setting: a scenario's ``rate`` default and unit (one table)."""
SEED, NOISE, INITIAL_STATE = _PLANT['seed'], _PLANT['noise_std_deg'], _PLANT['initial_state']
FRICTION, DELAY = _PLANT['coulomb_friction'], _PLANT['command_delay']
DURATION_UNIT = _PLANT['duration'].unit

# The one schema of both forms: (key, where, description[, the K form's description]).
# where: 'top' (the file's top level in both forms), 'actuator' (the top level of a
# single-actuator file, one block of a K-actuator file), 'single' (a single-actuator file
# only), 'K' (the K-actuator file's top level), 'block' (a K-actuator block only).
SCHEMA = (
    ('name', 'top', 'scenario name'),
    ('description', 'top', 'what the case shows, and the paper figure', 'what the case shows'),
    ('mode', 'actuator', 'force | position'),
    ('duration', 'top', f'simulated time [{DURATION_UNIT}]',
     f'simulated time [{DURATION_UNIT}], shared by every actuator'),
    ('rate', 'top', f'control rate [{RATE.unit}]',
     f'control rate [{RATE.unit}], shared by every actuator (default {RATE.default:g})'),
    ('seed', 'actuator', 'noise seed'),
    ('plant', 'actuator', 'overrides of Table 1 for the simulated plant'),
    ('controller_model', 'actuator',
     "overrides of the plant's parameters for the controllers' model"),
    ('controller', 'actuator', 'ControllerConfig settings (bandwidths, limits, eso_form)'),
    ('setpoint', 'actuator', 'profile spec: tau_d [N m] or load-angle reference [rad]'),
    ('load_torque', 'actuator', 'profile spec of the external load torque [N m]'),
    ('motor_torque', 'actuator', 'profile spec of an external motor-side torque [N m]'),
    ('noise_std_deg', 'actuator', f'[motor, load] measurement noise std [{NOISE.unit}]'),
    ('plant_coulomb_friction', 'actuator',
     f"Coulomb friction on the plant's motor [{FRICTION.unit}] (not in the model)"),
    ('plant_command_delay', 'actuator',
     f'transport delay of the torque command on the plant [{DELAY.unit}]'),
    ('initial_state', 'actuator', '[theta_m, theta_l, omega_m, omega_l]'),
    ('controllers', 'single', 'controller variants compared'),
    (MULTI_ACTUATOR_KEY, 'K', 'list of per-actuator blocks (ACTUATOR_KEYS), in actuator order'),
    ('variant', 'block', 'the one controller variant this actuator runs (default: the first '
     'of VARIANTS[mode], as a controller node)'),
)
"""Every key of a scenario file, in one place; the key tables below are its views."""


def _keys(*wheres, k_form=False):
    return {row[0]: row[3] if k_form and len(row) > 3 else row[2]
            for row in SCHEMA if row[1] in wheres}


SCENARIO_KEYS = _keys('top', 'actuator', 'single')
"""The keys of a single-actuator scenario file (the K = 1 form)."""

MULTI_SCENARIO_KEYS = _keys('top', 'K', k_form=True)
"""The top-level keys of a K-actuator scenario file."""

SHARED_KEYS = ('duration', 'rate')
"""The keys a K-actuator file sets once for every actuator (at its top level)."""

ACTUATOR_KEYS = {key: text for key, text in dict(
    _keys('actuator', 'top', 'block'),
    name=f'actuator name (required, unique, {ACTUATOR_NAME.pattern})').items()
    if key not in SHARED_KEYS}
"""The keys of one actuator block: a single scenario's, minus ``duration``/``rate``."""


@dataclass
class Scenario:
    """A closed-loop case. ``controller_config(variant)`` gives each controller's config."""

    name: str
    mode: str
    duration: float
    rate: float = RATE.default
    seed: int = SEED.default
    description: str = ''
    plant: SeaParameters = field(default_factory=SeaParameters)
    controller_model: SeaParameters = field(default_factory=SeaParameters)
    controller: dict = field(default_factory=dict)
    setpoint: object = None
    load_torque: object = None
    motor_torque: object = None
    noise_std_deg: tuple = tuple(NOISE.default)
    coulomb_friction: float = FRICTION.default
    command_delay: float = DELAY.default
    initial_state: tuple = tuple(INITIAL_STATE.default)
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


def _numbers(key, value, default, what):
    count = len(default)
    if not value:   # absent, null or []: the default
        return tuple(float(v) for v in default)
    if isinstance(value, (list, tuple)) and len(value) != count:
        raise InputError(f'noise_std_deg needs {len(NOISE.default)} values, initial_state '
                         f'{len(INITIAL_STATE.default)}')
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


def default_variant(mode: str) -> str:
    """Return the variant an actuator block without ``variant`` runs: ``VARIANTS[mode][0]``."""
    return VARIANTS[mode][0]


@dataclass(frozen=True)
class ActuatorCase:
    """
    One actuator of a :class:`MultiScenario`.

    Attributes
    ----------
    name : str or None
        The actuator's name (``hip``), unique in its scenario; None for the one actuator of a
        single-actuator file (it binds the single-actuator topics).
    variant : str or None
        The controller variant it runs; None in a single-actuator file, whose scenario's
        ``controllers`` are compared one after the other.
    scenario : Scenario
        Its single-actuator scenario (shared duration and rate; in a K-actuator file
        ``controllers == (variant,)`` and the name ``<scenario>/<actuator>``):
        ``run_scenario(case.scenario, case.variant)`` is this actuator run alone.

    """

    name: Optional[str]
    variant: Optional[str]
    scenario: Scenario


@dataclass(frozen=True)
class MultiScenario:
    """
    A closed-loop case of K >= 1 actuators stepped together at one rate.

    A single-actuator file is the K = 1 case with ``k_form`` False: one
    :class:`ActuatorCase` without a name (:attr:`single` is its scenario).

    Attributes
    ----------
    name, description : str
    duration : float
        Simulated time [s].
    rate : float
        Control rate [Hz].
    actuators : tuple of ActuatorCase
        In actuator order.
    source : str, optional
        The file it was read from.
    k_form : bool
        Read from a K-actuator file (a top-level ``actuators`` list): the actuators are
        named and bound to the K form's array topics.

    """

    name: str
    description: str
    duration: float
    rate: float
    actuators: Tuple[ActuatorCase, ...]
    source: Optional[str] = None
    k_form: bool = True

    @property
    def steps(self) -> int:
        """Return the number of control steps."""
        return int(round(self.duration * self.rate))

    @property
    def names(self) -> Tuple[str, ...]:
        """Return the actuator names, in actuator order."""
        return tuple(case.name for case in self.actuators)

    @property
    def single(self) -> Optional[Scenario]:
        """Return the scenario of a single-actuator file (None for a K-actuator one)."""
        return None if self.k_form else self.actuators[0].scenario

    def case(self, name: str) -> ActuatorCase:
        """Return the actuator called ``name`` (KeyError if there is none)."""
        for case in self.actuators:
            if case.name == name:
                return case
        raise KeyError(f'no actuator {name!r}; actuators: {list(self.names)}')

    def with_rate(self, rate) -> 'MultiScenario':
        """Return a copy at another control rate [Hz] (checked like ``Scenario.with_rate``)."""
        cases = tuple(replace(c, scenario=c.scenario.with_rate(rate)) for c in self.actuators)
        return replace(self, rate=cases[0].scenario.rate, actuators=cases)

    def with_duration(self, duration) -> 'MultiScenario':
        """Return a copy with another simulated time [s] (checked like ``with_rate``)."""
        cases = tuple(replace(c, scenario=c.scenario.with_duration(duration))
                      for c in self.actuators)
        return replace(self, duration=cases[0].scenario.duration, actuators=cases)


def read_scenario(data, k_form: bool = False, source=None) -> MultiScenario:
    """
    Validate a scenario mapping of either form and build its :class:`MultiScenario`.

    The one reader: a single-actuator file is read as the K = 1 case (its top level is its
    one actuator's block, with a ``controllers`` list of compared variants), a K-actuator
    file as the shared ``name``, ``duration`` and ``rate`` and one block per actuator, each
    block read by the same code.

    Parameters
    ----------
    data : dict
        The file's mapping (:data:`SCENARIO_KEYS`, or :data:`MULTI_SCENARIO_KEYS` with
        blocks of :data:`ACTUATOR_KEYS`).
    k_form : bool
        Read it as a K-actuator file.
    source : str, optional
        The file, named in every error.

    Raises
    ------
    InputError
        Naming ``source``, the offending key (``actuators[i] (name): key`` in a block) and
        what is wrong with it.

    """
    try:
        return _read(data, k_form, source)
    except InputError as error:
        raise InputError(f'{source}: {error}' if source else str(error)) from None


def scenario_from_dict(data: dict, source=None) -> Scenario:
    """
    Validate a single-actuator scenario mapping and build the :class:`Scenario`.

    Raises
    ------
    InputError
        Naming the offending key (and ``source`` if given) and what is wrong with it.

    """
    return read_scenario(data, False, source).actuators[0].scenario


def _name(name):
    if not isinstance(name, (str, int)) or isinstance(name, bool) or not str(name).strip():
        raise InputError(f'name must be a non-empty string, got {name!r:.80}')
    return str(name)


def _description(description):
    if isinstance(description, (list, dict)):
        raise InputError(f'scenario description must be text, got {description!r:.80}')
    return str(description or '')


def _read(data, k_form, source):
    keys = MULTI_SCENARIO_KEYS if k_form else SCENARIO_KEYS
    if not isinstance(data, dict):
        raise InputError(f'a {"K-actuator " if k_form else ""}scenario must be a mapping')
    unknown = [k for k in data if k not in keys]
    if unknown:
        message = _unknown('K-actuator scenario key' if k_form else 'scenario key', unknown,
                           list(keys))
        if k_form and set(unknown) & set(ACTUATOR_KEYS):
            message += ' (per-actuator settings go in each block under actuators:)'
        raise InputError(message)
    for key in ('name', 'duration', MULTI_ACTUATOR_KEY) if k_form else ('name', 'mode',
                                                                        'duration'):
        if key not in data:
            raise InputError(f'scenario needs {key!r} ({keys[key]})')
    name = _name(data['name'])
    if k_form:
        description = _description(data.get('description', ''))
    elif not isinstance(data['mode'], str) or data['mode'] not in VARIANTS:
        raise InputError(f'scenario mode must be one of {sorted(VARIANTS)}, '
                         f'got {data["mode"]!r:.80}')
    duration, rate = shared_timing(data['duration'], data.get('rate', RATE.default))
    if not k_form:
        scenario = _actuator_scenario(data, name, duration, rate, data.get('controllers'),
                                      source)
        return MultiScenario(name=name, description=scenario.description, duration=duration,
                             rate=rate, actuators=(ActuatorCase(None, None, scenario),),
                             source=source, k_form=False)
    blocks = data[MULTI_ACTUATOR_KEY]
    if not isinstance(blocks, list):
        raise InputError(f'{MULTI_ACTUATOR_KEY} must be a list of actuator blocks, '
                         f'got {blocks!r:.80}')
    if not blocks:
        raise InputError(f'{MULTI_ACTUATOR_KEY} is empty: a K-actuator scenario needs at '
                         'least one actuator block')
    cases, seen = [], {}
    for index, block in enumerate(blocks):
        case = _block(index, block, name, duration, rate)
        if case.name in seen:
            raise InputError(f'{MULTI_ACTUATOR_KEY}[{index}]: name {case.name!r} is already '
                             f'the name of {MULTI_ACTUATOR_KEY}[{seen[case.name]}]; actuator '
                             'names must be unique')
        seen[case.name] = index
        cases.append(case)
    return MultiScenario(name=name, description=description, duration=duration, rate=rate,
                         actuators=tuple(cases), source=source)


def _block(index, block, scenario_name, duration, rate) -> ActuatorCase:
    """Read block ``index`` of a K-actuator file: its name and variant, then its scenario."""
    where = f'{MULTI_ACTUATOR_KEY}[{index}]'
    if not isinstance(block, dict):
        raise InputError(f'{where} must be a mapping of actuator keys (name, mode, variant, '
                         f'...), got {block!r:.80}')
    name = block.get('name')
    if name is None:
        raise InputError(f"{where} needs 'name' ({ACTUATOR_KEYS['name']})")
    if not isinstance(name, str) or not ACTUATOR_NAME.fullmatch(name):
        raise InputError(f'{where}: name must match {ACTUATOR_NAME.pattern} (a letter, then '
                         f'letters, digits or _), got {name!r:.80}')
    where = f'{where} ({name})'
    unknown = [k for k in block if k not in ACTUATOR_KEYS]
    if unknown:
        hints = []
        if set(unknown) & set(SHARED_KEYS):
            hints.append('duration and rate are shared: set them at the top level')
        if 'controllers' in unknown:
            hints.append('an actuator runs one controller: variant: NAME')
        hint = f' ({"; ".join(hints)})' if hints else ''
        raise InputError(f'{where}: ' + _unknown('actuator key', unknown, list(ACTUATOR_KEYS))
                         + hint)
    mode = block.get('mode')
    if not isinstance(mode, str) or mode not in VARIANTS:
        raise InputError(f'{where}: mode must be one of {sorted(VARIANTS)}, got {mode!r:.80}')
    variant = block.get('variant')
    if variant is None:
        variant = default_variant(mode)
    if not isinstance(variant, str) or variant not in ALL_VARIANTS[mode]:
        raise InputError(f'{where}: variant {variant!r:.80} is not a {mode} controller; '
                         f'choose from {list(VARIANTS[mode])} (or open_loop)')
    try:
        scenario = _actuator_scenario(block, f'{scenario_name}/{name}', duration, rate,
                                      [variant], None)
    except InputError as error:
        raise InputError(f'{where}: {error}') from None
    return ActuatorCase(name=name, variant=variant, scenario=scenario)


def _actuator_scenario(values, name, duration, rate, controllers, source) -> Scenario:
    """Read one actuator's keys (a single file's top level, or a block): its Scenario."""
    mode = values['mode']
    seed = _integer('seed', values.get('seed', SEED.default), 0, SEED.maximum + 1)
    description = _description(values.get('description', ''))
    plant = _sea('plant', values.get('plant'))
    model = _sea('controller_model', values.get('controller_model'), base=plant)
    controller = _controller_settings(values.get('controller'))
    controllers = _controllers(mode, controllers)
    noise = _numbers('noise_std_deg', values.get('noise_std_deg'), NOISE.default,
                     f'[motor, load] in {NOISE.unit}')
    if min(noise) < 0:
        raise InputError(f'noise_std_deg must be >= 0 {NOISE.unit}, got {list(noise)}')
    friction = _non_negative('plant_coulomb_friction',
                             values.get('plant_coulomb_friction', FRICTION.default),
                             FRICTION.unit)
    delay = _non_negative('plant_command_delay',
                          values.get('plant_command_delay', DELAY.default), DELAY.unit)
    x0 = _numbers('initial_state', values.get('initial_state'), INITIAL_STATE.default,
                  '[theta_m rad, theta_l rad, omega_m rad/s, omega_l rad/s]')
    for key in ('setpoint', 'load_torque', 'motor_torque'):
        try:
            profile_from_spec(values.get(key))   # validate early
        except (TypeError, ValueError, KeyError) as error:
            raise InputError(f'{key}: {error}') from None
    scenario = Scenario(name=name, mode=mode, duration=duration, rate=rate, seed=seed,
                        description=description,
                        plant=plant, controller_model=model, controller=controller,
                        setpoint=values.get('setpoint'), load_torque=values.get('load_torque'),
                        motor_torque=values.get('motor_torque'), noise_std_deg=noise,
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
        return load_yaml(text)
    except yaml.YAMLError as error:
        mark = getattr(error, 'problem_mark', None)
        where = f' at line {mark.line + 1}, column {mark.column + 1}' if mark else ''
        problem = getattr(error, 'problem', None) or 'invalid YAML'
        hint = ' (YAML does not allow tabs for indentation)' if "'\\t'" in str(error) else ''
        raise InputError(f'{path}: not valid YAML{where}: {problem}{hint}') from None


def load_scenario(path) -> Scenario:
    """
    Read a single-actuator scenario YAML file (see ``config/scenarios/``).

    Raises
    ------
    InputError
        If the file cannot be read, is not valid YAML, or is not a valid scenario; the
        message names the file (and the line for a YAML error). A K-actuator file (a
        top-level ``actuators`` list) is refused with a message that says so: it is read by
        :func:`load_multi_scenario`.

    """
    data = read_scenario_yaml(path)
    if isinstance(data, dict) and MULTI_ACTUATOR_KEY in data:
        blocks = data[MULTI_ACTUATOR_KEY]
        count = f'{len(blocks)} actuators' if isinstance(blocks, list) else 'actuators'
        raise InputError(f'{path}: a K-actuator scenario ({count} under {MULTI_ACTUATOR_KEY}:), '
                         'not a single-actuator one; read it with '
                         'core.scenario.load_multi_scenario (sea_sim runs it)')
    return scenario_from_dict(data, source=str(path))


def multi_scenario_from_dict(data: dict, source=None) -> MultiScenario:
    """
    Validate a K-actuator scenario mapping and build the :class:`MultiScenario`.

    ``read_scenario(data, k_form=True, source)``: see :func:`read_scenario`.
    """
    return read_scenario(data, True, source)


def load_multi_scenario(path) -> MultiScenario:
    """
    Read a K-actuator scenario YAML file (``config/scenarios/leg_three_actuators.yaml``).

    Raises
    ------
    InputError
        If the file cannot be read, is not valid YAML, or is not a valid K-actuator
        scenario; the message names the file and the key.

    """
    data = read_scenario_yaml(path)
    if isinstance(data, dict) and MULTI_ACTUATOR_KEY not in data and 'mode' in data:
        raise InputError(f'{path}: a single-actuator scenario (no {MULTI_ACTUATOR_KEY}: list); '
                         'read it with core.scenario.load_scenario')
    return multi_scenario_from_dict(data, source=str(path))


def load_any_scenario(path) -> MultiScenario:
    """
    Read a scenario file of either form: a K-actuator one if it has ``actuators``.

    A single-actuator file is the K = 1 case (``k_form`` False, :attr:`MultiScenario.single`
    its :class:`Scenario`); errors are :func:`load_scenario`'s or
    :func:`load_multi_scenario`'s.
    """
    data = read_scenario_yaml(path)
    k_form = isinstance(data, dict) and MULTI_ACTUATOR_KEY in data
    return read_scenario(data, k_form, source=str(path))


def is_multi_actuator_file(path) -> bool:
    """
    Return whether the YAML file at ``path`` holds a top-level ``actuators`` (K actuators).

    Unreadable or invalid files are not (``False``): loading them reports the error.
    """
    try:
        data = read_scenario_yaml(path)
    except InputError:
        return False
    return isinstance(data, dict) and MULTI_ACTUATOR_KEY in data


def shared_timing(duration, rate=RATE.default):
    """
    Check the duration and rate of a scenario (shared by a K-actuator one's actuators).

    Parameters
    ----------
    duration : float
        Simulated time [s], > 0.
    rate : float
        Control rate [Hz], > 0.

    Returns
    -------
    (float, float)
        ``(duration, rate)`` as floats, checked against :data:`MAX_STEPS`.

    Raises
    ------
    InputError
        If either is not a finite number > 0, or the run is too large.

    """
    duration = _positive('duration', duration, DURATION_UNIT)
    rate = _positive('rate', rate, RATE.unit)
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

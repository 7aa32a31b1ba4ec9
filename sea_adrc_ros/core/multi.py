"""
K-actuator scenario files: several SEAs (a leg, a robot) run together, one block each.

A file has a top-level ``name``, ``description``, ``duration``, ``rate`` and ``actuators``,
a list of per-actuator blocks. A block is a single-actuator scenario
(:func:`~sea_adrc_ros.core.scenario.scenario_from_dict` builds it, the one parser) minus the
shared ``duration`` and ``rate``, with a required ``name`` and the ``variant`` its controller
runs instead of a ``controllers`` list:

.. code-block:: yaml

    name: leg
    duration: 4.0
    rate: 1000.0
    actuators:
      - {name: hip, mode: position, variant: model_eso, plant: {I_L: 0.05}}
      - {name: ankle, mode: force, variant: ladrc}

Every bad file ends in :class:`~sea_adrc_ros.core.errors.InputError` naming the file and the
key (docs/errors.md): ``actuators[1] (knee): ...`` for a block.
"""
from dataclasses import dataclass, replace
from typing import Optional, Tuple

from .errors import InputError
from .scenario import (MULTI_ACTUATOR_KEY, read_scenario_yaml, Scenario, scenario_from_dict,
                       SCENARIO_KEYS, shared_timing, unknown_keys_message)
from .settings import ACTUATOR_NAME, ALL_VARIANTS, VARIANTS

__all__ = ['ActuatorCase', 'MultiScenario', 'MULTI_SCENARIO_KEYS', 'ACTUATOR_KEYS',
           'ACTUATOR_NAME', 'load_multi_scenario', 'multi_scenario_from_dict',
           'is_multi_actuator_file', 'default_variant']


MULTI_SCENARIO_KEYS = {
    'name': 'scenario name',
    'description': 'what the case shows',
    'duration': 'simulated time [s], shared by every actuator',
    'rate': 'control rate [Hz], shared by every actuator (default 1000)',
    MULTI_ACTUATOR_KEY: 'list of per-actuator blocks (ACTUATOR_KEYS), in actuator order',
}
"""The top-level keys of a K-actuator scenario file."""

_SHARED = ('duration', 'rate')
ACTUATOR_KEYS = dict(
    {k: v for k, v in SCENARIO_KEYS.items() if k not in _SHARED + ('controllers', 'name')},
    name=f'actuator name (required, unique, {ACTUATOR_NAME.pattern})',
    variant='the one controller variant this actuator runs (default: the first of '
            'VARIANTS[mode], as a controller node)')
"""The keys of one actuator block: a single scenario's, minus ``duration``/``rate``."""


def default_variant(mode: str) -> str:
    """Return the variant an actuator block without ``variant`` runs: ``VARIANTS[mode][0]``."""
    return VARIANTS[mode][0]


@dataclass(frozen=True)
class ActuatorCase:
    """
    One actuator of a :class:`MultiScenario`.

    Attributes
    ----------
    name : str
        The actuator's name (``hip``), unique in its scenario.
    variant : str
        The controller variant it runs.
    scenario : Scenario
        Its single-actuator scenario (shared duration and rate, ``controllers ==
        (variant,)``, name ``<scenario>/<actuator>``): ``run_scenario(case.scenario,
        case.variant)`` is this actuator run alone.

    """

    name: str
    variant: str
    scenario: Scenario


@dataclass(frozen=True)
class MultiScenario:
    """
    A closed-loop case of K actuators stepped together at one rate.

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

    """

    name: str
    description: str
    duration: float
    rate: float
    actuators: Tuple[ActuatorCase, ...]
    source: Optional[str] = None

    @property
    def steps(self) -> int:
        """Return the number of control steps."""
        return int(round(self.duration * self.rate))

    @property
    def names(self) -> Tuple[str, ...]:
        """Return the actuator names, in actuator order."""
        return tuple(case.name for case in self.actuators)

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


def multi_scenario_from_dict(data: dict, source=None) -> MultiScenario:
    """
    Validate a K-actuator scenario mapping and build the :class:`MultiScenario`.

    Parameters
    ----------
    data : dict
        The file's mapping (:data:`MULTI_SCENARIO_KEYS`, blocks of :data:`ACTUATOR_KEYS`).
    source : str, optional
        The file, named in every error.

    Raises
    ------
    InputError
        Naming ``source``, the offending key (``actuators[i] (name): key`` in a block) and
        what is wrong with it.

    """
    try:
        return _multi_from_dict(data, source)
    except InputError as error:
        raise InputError(f'{source}: {error}' if source else str(error)) from None


def _multi_from_dict(data, source):
    if not isinstance(data, dict):
        raise InputError('a K-actuator scenario must be a mapping')
    unknown = [k for k in data if k not in MULTI_SCENARIO_KEYS]
    if unknown:
        hint = ''
        if set(unknown) & set(ACTUATOR_KEYS):
            hint = ' (per-actuator settings go in each block under actuators:)'
        raise InputError(unknown_keys_message('K-actuator scenario key', unknown,
                                              list(MULTI_SCENARIO_KEYS)) + hint)
    for key in ('name', 'duration', MULTI_ACTUATOR_KEY):
        if key not in data:
            raise InputError(f'scenario needs {key!r} ({MULTI_SCENARIO_KEYS[key]})')
    name = data['name']
    if not isinstance(name, (str, int)) or isinstance(name, bool) or not str(name).strip():
        raise InputError(f'name must be a non-empty string, got {name!r:.80}')
    description = data.get('description', '')
    if isinstance(description, (list, dict)):
        raise InputError(f'scenario description must be text, got {description!r:.80}')
    duration, rate = shared_timing(data['duration'], data.get('rate', 1000.0))
    blocks = data[MULTI_ACTUATOR_KEY]
    if not isinstance(blocks, list):
        raise InputError(f'{MULTI_ACTUATOR_KEY} must be a list of actuator blocks, '
                         f'got {blocks!r:.80}')
    if not blocks:
        raise InputError(f'{MULTI_ACTUATOR_KEY} is empty: a K-actuator scenario needs at '
                         'least one actuator block')
    cases, seen = [], {}
    for index, block in enumerate(blocks):
        case = _actuator(index, block, str(name), duration, rate)
        if case.name in seen:
            raise InputError(f'{MULTI_ACTUATOR_KEY}[{index}]: name {case.name!r} is already '
                             f'the name of {MULTI_ACTUATOR_KEY}[{seen[case.name]}]; actuator '
                             'names must be unique')
        seen[case.name] = index
        cases.append(case)
    return MultiScenario(name=str(name), description=str(description or ''),
                         duration=duration, rate=rate, actuators=tuple(cases), source=source)


def _actuator(index, block, scenario_name, duration, rate) -> ActuatorCase:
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
        if set(unknown) & set(_SHARED):
            hints.append('duration and rate are shared: set them at the top level')
        if 'controllers' in unknown:
            hints.append('an actuator runs one controller: variant: NAME')
        hint = f' ({"; ".join(hints)})' if hints else ''
        raise InputError(f'{where}: '
                         + unknown_keys_message('actuator key', unknown, list(ACTUATOR_KEYS))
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
    single = {k: v for k, v in block.items() if k != 'variant'}
    single.update(name=f'{scenario_name}/{name}', duration=duration, rate=rate,
                  controllers=[variant])
    try:
        scenario = scenario_from_dict(single)
    except InputError as error:
        raise InputError(f'{where}: {error}') from None
    return ActuatorCase(name=name, variant=variant, scenario=scenario)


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

"""Scenario files: one paper case (plant, disturbances, setpoint, controllers) in YAML."""
from dataclasses import dataclass, field
import math
from pathlib import Path
from typing import Optional

import yaml

from .controllers import ControllerConfig, DesignError, VARIANTS
from .params import SeaParameters
from .profiles import profile_from_spec

__all__ = ['Scenario', 'load_scenario', 'scenario_from_dict', 'SCENARIO_KEYS']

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

    def disturbance_events(self) -> tuple:
        """Return the times [s] where an external torque profile steps or starts."""
        events = set(profile_from_spec(self.load_torque).breakpoints()) \
            | set(profile_from_spec(self.motor_torque).breakpoints())
        return tuple(sorted(float(e) for e in events))

    def with_rate(self, rate):
        """Return a copy at another control rate [Hz]."""
        from dataclasses import replace
        return replace(self, rate=float(rate))


def scenario_from_dict(data: dict, source=None) -> Scenario:
    """Validate a scenario mapping; ``ValueError`` names the offending key."""
    if not isinstance(data, dict):
        raise ValueError('a scenario must be a mapping')
    unknown = sorted(set(data) - set(SCENARIO_KEYS))
    if unknown:
        raise ValueError(f'unknown scenario key(s) {unknown}; known: {sorted(SCENARIO_KEYS)}')
    for key in ('name', 'mode', 'duration'):
        if key not in data:
            raise ValueError(f'scenario needs {key!r} ({SCENARIO_KEYS[key]})')
    mode = data['mode']
    if mode not in VARIANTS:
        raise ValueError(f'scenario mode must be one of {sorted(VARIANTS)}, got {mode!r}')
    duration = float(data['duration'])
    rate = float(data.get('rate', 1000.0))
    if not (math.isfinite(duration) and duration > 0):
        raise ValueError(f'scenario duration must be > 0 s, got {duration}')
    if not (math.isfinite(rate) and rate > 0):
        raise ValueError(f'scenario rate must be > 0 Hz, got {rate}')
    plant = SeaParameters.from_mapping(data.get('plant') or {})
    model = SeaParameters.from_mapping(data.get('controller_model') or {}, base=plant)
    controllers = tuple(data.get('controllers') or VARIANTS[mode])
    for variant in controllers:
        if variant not in VARIANTS[mode]:
            raise ValueError(f'controller {variant!r} is not a {mode} controller; '
                             f'choose from {list(VARIANTS[mode])}')
    noise = tuple(float(v) for v in (data.get('noise_std_deg') or (0.0, 0.0)))
    x0 = tuple(float(v) for v in (data.get('initial_state') or (0.0,) * 4))
    if len(noise) != 2 or len(x0) != 4:
        raise ValueError('noise_std_deg needs 2 values, initial_state 4')
    for key in ('setpoint', 'load_torque', 'motor_torque'):
        profile_from_spec(data.get(key))   # validate early
    scenario = Scenario(name=str(data['name']), mode=mode, duration=duration, rate=rate,
                        seed=int(data.get('seed', 0)),
                        description=str(data.get('description', '')),
                        plant=plant, controller_model=model,
                        controller=dict(data.get('controller') or {}),
                        setpoint=data.get('setpoint'), load_torque=data.get('load_torque'),
                        motor_torque=data.get('motor_torque'), noise_std_deg=noise,
                        initial_state=x0, controllers=controllers, source=source)
    for variant in controllers:
        try:
            scenario.controller_config(variant).validate()
        except DesignError as error:
            raise ValueError(f'scenario {scenario.name}, controller {variant}: {error}') from error
    return scenario


def load_scenario(path) -> Scenario:
    """Read a scenario YAML file (see ``config/scenarios/``)."""
    path = Path(path)
    with path.open() as stream:
        data = yaml.safe_load(stream)
    return scenario_from_dict(data, source=str(path))

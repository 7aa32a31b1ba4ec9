"""
K-actuator scenario files: several SEAs (a leg, a robot) run together, one block each.

A file has a top-level ``name``, ``description``, ``duration``, ``rate`` and ``actuators``,
a list of per-actuator blocks. A block is a single-actuator scenario minus the shared
``duration`` and ``rate``, with a required ``name`` and the ``variant`` its controller runs
instead of a ``controllers`` list:

.. code-block:: yaml

    name: leg
    duration: 4.0
    rate: 1000.0
    actuators:
      - {name: hip, mode: position, variant: model_eso, plant: {I_L: 0.05}}
      - {name: ankle, mode: force, variant: ladrc}

The schema and the reader are :mod:`sea_adrc_ros.core.scenario`'s, the same for both forms
(a single-actuator file is the K = 1 case); this module names the K form's entry points.
Every bad file ends in :class:`~sea_adrc_ros.core.errors.InputError` naming the file and the
key (docs/errors.md): ``actuators[1] (knee): ...`` for a block.
"""
from .scenario import (ACTUATOR_KEYS, ActuatorCase, default_variant, is_multi_actuator_file,
                       load_multi_scenario, multi_scenario_from_dict, MULTI_SCENARIO_KEYS,
                       MultiScenario)
from .settings import ACTUATOR_NAME

__all__ = ['ActuatorCase', 'MultiScenario', 'MULTI_SCENARIO_KEYS', 'ACTUATOR_KEYS',
           'ACTUATOR_NAME', 'load_multi_scenario', 'multi_scenario_from_dict',
           'is_multi_actuator_file', 'default_variant']

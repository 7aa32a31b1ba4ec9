r"""
The one YAML loader of the package's files: YAML 1.2's numbers in PyYAML's safe loader.

PyYAML follows YAML 1.1, where a float needs a dot and a signed exponent: ``5e-1``, ``1E3``,
``1.0e3`` and ``.5e1`` are strings there, so ``k: 5e-1`` in a scenario was refused as "must
be a number, got '5e-1'". :class:`Yaml12Loader` adds YAML 1.2's float rule (its core
schema, ``[-+]?(\.[0-9]+|[0-9]+(\.[0-9]*)?)([eE][-+]?[0-9]+)?``) for the forms with an
exponent, so every number-shaped scalar is a number; everything else is PyYAML's safe
loader as before (``yes``/``no`` stay booleans, quoted ``'5e-1'`` stays a string, and a
plain integer stays an ``int``). The scenario reader (:mod:`sea_adrc_ros.core.scenario`)
and the model files of ``sea_identify --initial`` and ``sea_tune --model``
(:mod:`sea_adrc_ros.tools.model_file`) read through :func:`load_yaml`.
"""
import re

import yaml

__all__ = ['load_yaml', 'Yaml12Loader', 'YAML12_EXPONENT_FLOAT']

YAML12_EXPONENT_FLOAT = re.compile(
    r'^[-+]?(?:\.[0-9]+|[0-9]+(?:\.[0-9]*)?)[eE][-+]?[0-9]+$')
"""YAML 1.2 floats with an exponent (those YAML 1.1 reads as strings): ``5e-1``, ``.5e1``."""


class Yaml12Loader(yaml.SafeLoader):
    """PyYAML's ``SafeLoader`` that reads YAML 1.2's exponent floats as floats."""


Yaml12Loader.add_implicit_resolver('tag:yaml.org,2002:float', YAML12_EXPONENT_FLOAT,
                                   list('-+0123456789.'))


def load_yaml(stream):
    """
    Parse one YAML document (a string or a text stream) with :class:`Yaml12Loader`.

    Raises
    ------
    yaml.YAMLError
        If it is not valid YAML (as ``yaml.safe_load``).

    """
    return yaml.load(stream, Loader=Yaml12Loader)   # a SafeLoader: no arbitrary objects

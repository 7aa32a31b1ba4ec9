"""
Read an SEA model from a YAML file.

The one reader of ``sea_identify --initial`` and ``sea_tune --model``.
"""
from sea_adrc_ros.core.errors import InputError
from sea_adrc_ros.core.params import SEA_FIELDS, SeaParameters
from sea_adrc_ros.core.settings import MODEL_PREFIX

__all__ = ['read_sea_model']


def read_sea_model(path, flag) -> SeaParameters:
    """
    Return the SEA model of a params file, a scenario (its ``plant:``) or a plain mapping.

    A ``controller_node`` params file gives ``model.X`` (flat, as ``sea_identify`` writes
    it) or a nested ``model:`` mapping under ``/**: ros__parameters:``; a scenario its
    ``plant:`` block; a plain mapping names such as ``I_M`` at the top level.

    Parameters
    ----------
    path : str or Path
        The YAML file.
    flag : str
        The command-line flag that named it (``--initial``, ``--model``), for messages.

    Raises
    ------
    InputError
        If the file cannot be read, is not YAML or holds no valid SEA parameters (the
        message names the flag and the file).

    """
    import yaml

    from sea_adrc_ros.core.yaml_loader import load_yaml
    try:
        with open(path, encoding='utf-8') as stream:
            data = load_yaml(stream)
    except OSError as error:
        raise InputError(f'{flag} {path}: cannot read: {error.strerror or error}') from None
    except (yaml.YAMLError, UnicodeDecodeError):
        raise InputError(f'{flag} {path}: not valid YAML') from None
    values = {}
    if isinstance(data, dict):
        for node in data.values():                       # /**: ros__parameters: model.X
            params = node.get('ros__parameters') if isinstance(node, dict) else None
            if isinstance(params, dict):
                values.update({k[len(MODEL_PREFIX):]: v for k, v in params.items()
                               if k.startswith(MODEL_PREFIX)})
                if isinstance(params.get('model'), dict):
                    values.update(params['model'])
        if not values and isinstance(data.get('plant'), dict):
            values = data['plant']
        if not values:
            values = {k: v for k, v in data.items() if k in SEA_FIELDS}
    if not values:
        raise InputError(f'{flag} {path}: no SEA parameters (model.* of a params file, a '
                         "scenario's plant: or names such as I_M)")
    unknown = sorted(set(values) - set(SEA_FIELDS))
    if unknown:
        raise InputError(f'{flag} {path}: unknown SEA parameter(s) {unknown}')
    try:
        return SeaParameters.from_mapping(values)
    except (TypeError, ValueError) as error:
        raise InputError(f'{flag} {path}: {error}') from None

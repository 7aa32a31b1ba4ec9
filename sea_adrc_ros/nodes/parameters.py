"""
Node parameters from the one table (core.settings): descriptors, declaration, overrides.

Every node declares its parameters here, with descriptors (description, range, read-only)
generated from :mod:`sea_adrc_ros.core.settings`; ``--ros-args`` overrides are checked
before ``rclpy.init`` sees them (:func:`check_ros_args`) and against what the node declared
(:func:`check_overrides_declared`). :class:`CandidateSettings` maps a change of them onto
candidate configurations of every actuator and commits only a valid whole.
"""
import math
import sys

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rcl_interfaces.msg import ParameterType, SetParametersResult
import yaml

__all__ = ['float_descriptor', 'int_descriptor', 'plain_descriptor', 'parse_spec',
           'setting_descriptor', 'declare_settings', 'declare_actuator_settings',
           'check_ros_args', 'check_overrides_declared', 'RCLPY_PARAMETERS', 'WILDCARD_FILE',
           'CandidateSettings']


INF = math.inf


def float_descriptor(description: str, lo: float = -INF, hi: float = INF,
                     read_only: bool = False) -> ParameterDescriptor:
    """Build a DOUBLE parameter descriptor with a range ``[lo, hi]`` (inf allowed)."""
    return ParameterDescriptor(
        type=ParameterType.PARAMETER_DOUBLE, description=description, read_only=read_only,
        floating_point_range=[FloatingPointRange(from_value=float(lo), to_value=float(hi),
                                                 step=0.0)])


def int_descriptor(description: str, lo: int, hi: int,
                   read_only: bool = False) -> ParameterDescriptor:
    """Build an INTEGER parameter descriptor with a range ``[lo, hi]``."""
    return ParameterDescriptor(
        type=ParameterType.PARAMETER_INTEGER, description=description, read_only=read_only,
        integer_range=[IntegerRange(from_value=int(lo), to_value=int(hi), step=1)])


def plain_descriptor(description: str, read_only: bool = False, dynamic_typing: bool = False,
                     additional_constraints: str = '') -> ParameterDescriptor:
    """Build a descriptor without a numeric range (strings, booleans, arrays, typed by default)."""
    return ParameterDescriptor(description=description, read_only=read_only,
                               dynamic_typing=dynamic_typing,
                               additional_constraints=additional_constraints)


def setting_descriptor(setting, mode: str = 'force') -> ParameterDescriptor:
    """
    Build the parameter descriptor of a :class:`~sea_adrc_ros.core.settings.Setting`.

    The description carries the unit and the range text; numbers get the table's static
    range as ``floating_point_range``, strings with choices ``additional_constraints``.
    """
    unit = f' [{setting.unit}]' if setting.unit else ''
    text = setting.range_text(mode).replace('\\|', '|')
    description = f'{setting.description}{unit}' + (f'; {text}' if text else '')
    if setting.used_by:
        description += f' ({setting.used_by})'
    if setting.kind == 'float':
        lo, hi = setting.descriptor_range
        return float_descriptor(description, lo, hi, read_only=setting.read_only)
    if setting.kind == 'int':
        return int_descriptor(description, int(setting.minimum), int(setting.maximum),
                              read_only=setting.read_only)
    return plain_descriptor(description, read_only=setting.read_only,
                            dynamic_typing=setting.kind == 'spec',
                            additional_constraints=text if setting.choices else '')


def _empty_array(kind):
    # a statically typed, uninitialised parameter (an override still sets it): rclpy infers
    # BYTE_ARRAY from [] and refuses a ParameterValue default
    from rclpy.parameter import Parameter
    return Parameter.Type.STRING_ARRAY if kind == 'strings' else Parameter.Type.DOUBLE_ARRAY


def _value(node, name):
    from rclpy.exceptions import ParameterUninitializedException
    try:
        return node.get_parameter(name).value
    except ParameterUninitializedException:
        return None


def declare_settings(node, settings, mode: str = 'force', defaults=None) -> dict:
    """
    Declare every setting on ``node`` with its descriptor and default (or ``defaults``).

    Returns ``{name: value}`` as given (parameter overrides, ``--params-file``), checked
    against the table: a bad value raises ``SettingError`` naming it.
    """
    from rclpy.exceptions import InvalidParameterValueException
    from sea_adrc_ros.core.settings import check_values, SettingError
    defaults = defaults or {}
    for s in settings:
        value = defaults.get(s.name, s.node_default_for(mode))
        if isinstance(value, (list, tuple)) and not value:
            # rclpy infers BYTE_ARRAY from an empty list: give the array type instead
            value = _empty_array(s.kind)
        try:
            node.declare_parameter(s.name, value, setting_descriptor(s, mode))
        except InvalidParameterValueException as exc:   # out of the descriptor's range
            raise SettingError(f'{s.name}: {exc}') from None
    values = {}
    for s in settings:
        value = _value(node, s.name)
        values[s.name] = [] if value is None and s.kind in ('strings', 'floats') else value
    check_values(settings, values, mode)
    return values


def declare_actuator_settings(node, actuator: str, settings, mode: str = 'force') -> dict:
    """
    Declare ``<actuator>.<setting>`` for every setting: one actuator's own values (K form).

    Each is declared *not set* (dynamically typed, the table's descriptor and range
    otherwise), so an actuator without its own value takes the node-level one, also after a
    runtime change of the node-level parameter.

    Returns
    -------
    dict
        ``{setting name: own value}`` for the settings given for this actuator (parameter
        overrides, ``--params-file``), checked against the table: a bad value raises
        ``SettingError`` naming ``<actuator>.<setting>``.

    """
    from rclpy.exceptions import InvalidParameterValueException
    from sea_adrc_ros.core.settings import SettingError
    own = {}
    for s in settings:
        name = f'{actuator}.{s.name}'
        descriptor = setting_descriptor(s, mode)
        descriptor.dynamic_typing = True
        descriptor.description = f'{actuator}: {descriptor.description} (unset: the ' \
            f'node-level {s.name})'
        try:
            node.declare_parameter(name, None, descriptor)
        except InvalidParameterValueException as exc:   # out of the descriptor's range
            raise SettingError(f'{name}: {exc}') from None
        value = node.get_parameter(name).value
        if value is None:
            continue
        try:
            s.check(value, mode)
        except SettingError as exc:
            raise SettingError(f'{actuator}.{exc}') from None
        own[s.name] = value
    return own


def parse_spec(value):
    """
    Parse a profile or structured parameter value -> Python object.

    Numbers pass through; a string is parsed as YAML (JSON is YAML), so
    ``-p load_torque:="{type: step, time: 1.0, final: 0.1}"`` and a quoted string in a params
    file both work. An empty string or ``'none'`` means no profile (``None``).

    Raises
    ------
    ValueError
        If the string is not valid YAML.

    """
    if isinstance(value, bool):
        raise ValueError(f'a profile cannot be a boolean ({value!r})')
    if isinstance(value, (int, float)):
        return float(value)
    if isinstance(value, str):
        text = value.strip()
        if text.lower() in ('', 'none', 'null', '~'):
            return None
        try:
            return yaml.safe_load(text)
        except yaml.YAMLError as exc:
            raise ValueError(f'not valid YAML/JSON: {exc}') from None
    if isinstance(value, (list, tuple)):
        return [float(v) for v in value]
    raise ValueError(f'cannot interpret {value!r} as a profile spec')


def _check_override(rule: str):
    name, sep, value = rule.partition(':=')
    if not sep or not name:
        raise ValueError(f'-p {rule!r}: a parameter override is NAME:=VALUE')
    try:
        parsed = yaml.safe_load(value) if value.strip() else ''
    except yaml.YAMLError as exc:
        raise ValueError(f'-p {rule!r}: the value is not valid YAML '
                         f'({" ".join(str(exc).split())})') from None
    items = parsed if isinstance(parsed, list) else [parsed]
    if any(isinstance(v, (dict, list)) for v in items) or \
            isinstance(parsed, list) and len({type(v) for v in parsed}) > 1:
        raise ValueError(
            f'-p {rule!r}: a ROS parameter value is a scalar or a list of scalars of one type; '
            'pass a profile or list of profiles as a quoted string: '
            f"-p {name}:=\"'{value}'\"")


def _flatten(prefix, tree):
    if isinstance(tree, dict):
        for key, value in tree.items():
            yield from _flatten(f'{prefix}.{key}' if prefix else str(key), value)
    else:
        yield prefix


def check_ros_args(args) -> dict:
    """
    Check the ``--ros-args`` of a command line before ``rclpy.init`` sees them.

    rcl rejects a bad ``-p`` value or a missing ``--params-file`` with a log line and a
    traceback; this names the argument and what is wrong in one ``ValueError`` line instead.
    Only ``-p``/``--param`` and ``--params-file`` are checked; the rest is left to rcl.

    Returns
    -------
    dict
        ``{node name or '/**': set of parameter names}`` that the command line sets
        (``-p`` names count for every node), for :func:`check_overrides_declared`.

    """
    names = {}
    argv = list(args if args is not None else sys.argv)
    in_ros_args = False
    i = 0
    while i < len(argv):
        arg = argv[i]
        if arg == '--ros-args':
            in_ros_args = True
        elif arg == '--':
            in_ros_args = False
        elif in_ros_args and arg in ('-p', '--param', '--params-file'):
            if i + 1 >= len(argv):
                raise ValueError(f'{arg} needs a value')
            value = argv[i + 1]
            if arg == '--params-file':
                try:
                    with open(value) as stream:
                        document = yaml.safe_load(stream)
                except OSError as exc:
                    raise ValueError(f'--params-file {value}: {exc.strerror}') from None
                except yaml.YAMLError as exc:
                    raise ValueError(f'--params-file {value}: not valid YAML '
                                     f'({" ".join(str(exc).split())})') from None
                if not isinstance(document, dict):
                    raise ValueError(f'--params-file {value}: not a parameters file '
                                     '(expected NODE: {ros__parameters: {...}})')
                for node_name, section in document.items():
                    if isinstance(section, dict) and \
                            isinstance(section.get('ros__parameters'), dict):
                        key = WILDCARD_FILE if str(node_name) in ('/**', '**') \
                            else str(node_name)
                        names.setdefault(key, set()).update(
                            _flatten('', section['ros__parameters']))
            else:
                _check_override(value)
                rule = value.partition(':=')[0]
                node_name, sep, param = rule.rpartition(':')
                names.setdefault(node_name if sep else '/**', set()).add(param)
            i += 1
        i += 1
    return names


#: Parameters every rclpy node declares itself.
RCLPY_PARAMETERS = {'use_sim_time', 'start_type_description_service'}
#: Key of :func:`check_ros_args`' result for a params file's ``/**`` section (shared by all
#: nodes of a launch, so a name another node owns is only a WARN there).
WILDCARD_FILE = '/** (params file)'


def check_overrides_declared(node, names: dict) -> None:
    """
    Raise ``ValueError`` naming the parameters the command line sets but ``node`` lacks.

    rclpy ignores an override of a parameter a node does not declare, so a typo
    (``-p torque_limt:=0.5``) would run with the default silently; this makes it an error
    for ``-p`` and for a params-file section named after the node. Names in a params file's
    ``/**`` section that the node lacks are a WARN (such a file may serve several nodes).
    ``names`` is :func:`check_ros_args`' result; sections for other nodes are skipped.
    """
    full = node.get_fully_qualified_name()
    declared = set(node.list_parameters([], 0).names) | RCLPY_PARAMETERS   # depth 0: all
    strict = set()
    for key, params in names.items():
        if key in ('/**', node.get_name(), full, full.lstrip('/')):
            strict |= params
    unknown = sorted(strict - declared)
    if unknown:
        raise ValueError(f'unknown parameter(s) {", ".join(unknown)} (not declared by '
                         f'{node.get_name()}; see docs/ros.md)')
    shared = sorted(names.get(WILDCARD_FILE, set()) - declared)
    if shared:
        node.get_logger().warn(f'params file /** sets parameter(s) this node does not have, '
                               f'ignored: {", ".join(shared)}')


def _mode_dependent(s) -> bool:
    return s.node_default_for('force') != s.node_default_for('position')


class CandidateSettings:
    """
    Map changed ROS parameters onto every actuator's candidate; commit only a valid whole.

    As control_toolbox's ``PidROS``: a change is applied to a copy of the node-level values
    (``<setting>``) and of each actuator's own ones (``<actuator>.<setting>``, K form), each
    affected actuator's candidate is built by ``build`` (the core's own checks), and the change
    is refused with the first reason unless every candidate is built; :meth:`commit` (from
    the post-set callback) then hands over what :meth:`propose` accepted. A node-level value
    of an actuator without its own follows the node; a setting whose default depends on the
    mode follows it only when it was changed from the node mode's default or the actuator
    runs in the node's mode (otherwise the actuator's mode's default).

    Parameters
    ----------
    node : rclpy.node.Node
        Where the node-level values are read (``get_parameter``).
    settings : sequence of Setting
        The settings that define a candidate (node level, and per actuator in the K form).
    checked : sequence of Setting
        Node-level settings a change is only checked against the table for.
    mode : str
        The node's mode ('force' or 'position').
    actuators : sequence of (str, str, dict)
        ``(name, mode, own values)`` per actuator; the name ``''`` has no own parameters
        (the single-actuator form) and labels no reason.
    build : callable
        ``build(k, values) -> candidate`` for actuator ``k``'s effective ``{setting: value}``;
        raises ``ValueError`` or ``TypeError`` with the reason.

    """

    def __init__(self, node, settings, checked, mode, actuators, build):
        self._node = node
        self.settings = {s.name: s for s in settings}
        self.checked = {s.name: s for s in checked}
        self.mode = mode
        self.names = [name for name, _, _ in actuators]
        self.modes = [m for _, m, _ in actuators]
        self.own = [dict(own) for _, _, own in actuators]
        self._build = build
        self._pending = {}

    def node_values(self) -> dict:
        """Return the node-level values of the settings, as the parameters hold them now."""
        return {n: self._node.get_parameter(n).value for n in self.settings}

    def values(self, k: int, node_values=None, own=None) -> dict:
        """Return actuator ``k``'s effective settings: its own, else the node-level ones."""
        node_values = self.node_values() if node_values is None else node_values
        own = self.own[k] if own is None else own
        mode = self.modes[k]
        values = {}
        for s in self.settings.values():
            if own.get(s.name) is not None:
                values[s.name] = own[s.name]
                continue
            value = node_values[s.name]
            if mode != self.mode and _mode_dependent(s) and value == s.node_default_for(self.mode):
                value = s.node_default_for(mode)         # not chosen: its mode's default
            values[s.name] = value
        return values

    def build(self, k: int, node_values=None, own=None):
        """Build actuator ``k``'s candidate; a failure raises ValueError (named in K form)."""
        try:
            return self._build(k, self.values(k, node_values, own))
        except (ValueError, TypeError) as exc:       # DesignError is a ValueError
            label = f'{self.names[k]}: ' if self.names[k] else ''
            raise ValueError(f'{label}{exc}') from None

    def build_all(self) -> list:
        """Build every actuator's candidate from the parameters now (configure)."""
        node_values = self.node_values()
        return [self.build(k, node_values) for k in range(len(self.names))]

    def propose(self, params) -> SetParametersResult:
        """Validate a parameter change on copies; keep its candidates for :meth:`commit`."""
        from sea_adrc_ros.core.settings import SettingError
        node_values = self.node_values()
        owns = {name: dict(own) for name, own in zip(self.names, self.own) if name}
        affected = set()
        self._pending = {}
        for p in params:
            head, _, tail = p.name.partition('.')
            if p.name in self.settings:
                node_values[p.name] = p.value
                affected.update(k for k, own in enumerate(self.own)
                                if own.get(p.name) is None)
            elif head in owns and tail in self.settings:
                k = self.names.index(head)
                if p.value is not None:
                    try:
                        self.settings[tail].check(p.value, self.modes[k])
                    except SettingError as exc:
                        return SetParametersResult(successful=False, reason=f'{head}.{exc}')
                owns[head][tail] = p.value
                affected.add(k)
            elif p.name in self.checked:
                try:
                    self.checked[p.name].check(p.value, self.mode)
                except SettingError as exc:
                    return SetParametersResult(successful=False, reason=str(exc))
        pending = {}
        for k in sorted(affected):
            own = owns.get(self.names[k], self.own[k])
            try:
                pending[k] = (self.build(k, node_values, own), own)
            except ValueError as exc:
                return SetParametersResult(successful=False, reason=str(exc))
        self._pending = pending
        return SetParametersResult(successful=True)

    def commit(self) -> dict:
        """Return ``{k: candidate}`` of the accepted change (own values taken over), once."""
        pending, self._pending = self._pending, {}
        for k, (_, own) in pending.items():
            self.own[k] = {n: v for n, v in own.items() if v is not None}
        return {k: candidate for k, (candidate, _) in pending.items()}

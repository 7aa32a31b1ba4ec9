"""
Node parameters from the one table (core.settings): descriptors, declaration, changes.

Every node declares its parameters here, with descriptors (description, range, read-only)
generated from :mod:`sea_adrc_ros.core.settings`, and installs :func:`guard_parameters`
(no parameter can be unset, rules across parameters hold at start and on every change).
:class:`CandidateSettings` maps a change of them onto candidate configurations of every
actuator and commits only a valid whole. The command line's overrides are checked in
:mod:`sea_adrc_ros.nodes.ros_args`.
"""
import math

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rcl_interfaces.msg import ParameterType, SetParametersResult
from sea_adrc_ros.core.safety import check_tolerances, TOLERANCE_SETTINGS
import yaml

__all__ = ['float_descriptor', 'int_descriptor', 'plain_descriptor', 'parse_spec',
           'setting_descriptor', 'declare_settings', 'declare_actuator_settings',
           'guard_parameters', 'TOLERANCE_RULE', 'CandidateSettings']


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


#: The controller's rule across its stamp and time tolerances (core.safety.check_tolerances).
TOLERANCE_RULE = (TOLERANCE_SETTINGS, check_tolerances)


def guard_parameters(node, rules=()) -> None:
    """
    Install the guard every node of the package has on its parameter changes.

    * A set of type ``PARAMETER_NOT_SET`` (``ros2 param delete``, or ``~/set_parameters``
      with an unset value) would undeclare the parameter in rclpy: every later set and
      configure of the node would fail for good. It is refused, naming the parameter(s).
    * ``rules``: ``(names, check)`` pairs; ``check(*values)`` of the parameters ``names``
      raises ``ValueError`` naming the rule they break (e.g. :data:`TOLERANCE_RULE`). They
      are checked now, so a node that starts with values breaking one raises that
      ``ValueError`` (one line, exit 1 from ``run_main``), and on every change, with the
      proposed values over the current ones: a change that breaks one is refused with it.

    rclpy calls the on-set callback installed last first: install this after the node's
    own, so an unset value is refused before they see it.
    """
    from rclpy.parameter import Parameter

    def check(values):
        for names, rule in rules:
            rule(*(values[n] for n in names))

    check({n: node.get_parameter(n).value for names, _ in rules for n in names})

    def guard(params) -> SetParametersResult:
        # (a declaration without a value, as of ``<actuator>.<setting>``, is not an unset)
        unset = [p.name for p in params
                 if p.type_ == Parameter.Type.NOT_SET and node.has_parameter(p.name)]
        if unset:
            return SetParametersResult(successful=False, reason=(
                f'{", ".join(unset)}: a parameter cannot be unset or deleted (set a value '
                'instead)'))
        values = {n: node.get_parameter(n).value for names, _ in rules for n in names}
        values.update((p.name, p.value) for p in params if p.name in values)
        try:
            check(values)
        except ValueError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    node.add_on_set_parameters_callback(guard)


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

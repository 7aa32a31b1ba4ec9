"""
The command line's ``--ros-args``: checked before ``rclpy.init``, then against the node.

:func:`check_ros_args` names a bad ``-p`` value or params file in one line before rcl sees
it; :func:`check_overrides_declared` then refuses an override of a parameter the node does
not declare and WARNs about a params file that has no section for the node (rclpy would
ignore both silently). :func:`section_applies` is rcl's rule for which section of a params
file a node reads.
"""
import re
import sys

import yaml

__all__ = ['check_ros_args', 'check_overrides_declared', 'section_applies', 'RosArgs',
           'RCLPY_PARAMETERS', 'WILDCARD_FILE']


class RosArgs(dict):
    """
    ``{node name or '/**': set of parameter names}`` a command line sets, and its params files.

    ``files`` lists ``(path, sections)`` per ``--params-file``: the top-level keys of the file
    (node names), in its order, and ``applying`` the keys that carry ``ros__parameters``.
    """

    def __init__(self):
        super().__init__()
        self.files = []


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
    RosArgs
        ``{node name or '/**': set of parameter names}`` that the command line sets
        (``-p`` names count for every node), and the params files' sections, for
        :func:`check_overrides_declared`.

    """
    names = RosArgs()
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
                names.files.append((value, [str(key) for key in document], [
                    str(key) for key, section in document.items()
                    if isinstance(section, dict) and
                    isinstance(section.get('ros__parameters'), dict)]))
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
    ``names`` is :func:`check_ros_args`' result; sections for other nodes are skipped. A
    params file none of whose sections applies to the node (:func:`section_applies`: a
    misspelt node name, another namespace) is a WARN naming the sections it has and the names
    looked for: rclpy would start with the defaults without a word.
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
    for path, sections, applying in getattr(names, 'files', ()):
        if not any(section_applies(key, node.get_name(), full) for key in applying):
            node.get_logger().warn(
                f'params file {path} has no section for this node, so none of its values '
                f'apply: it has {", ".join(sections) or "no section"}; looked for '
                f'{node.get_name()}, {full}, /** (or a wildcard matching {full})')


def _wildcard(key: str) -> str:
    """Return the regular expression of an rcl node-name key (``*``: one token, ``**``: any)."""
    parts = []
    for token in key.lstrip('/').split('/'):
        parts.append('(?:/[^/]+)*' if token == '**' else '/[^/]+' if token == '*'
                     else '/' + re.escape(token))
    return ''.join(parts)


def section_applies(key: str, name: str, full: str) -> bool:
    """
    Whether a params file's section ``key`` applies to the node ``name`` (``full``: with ns).

    As rcl reads it: the node's name, its fully qualified name (with or without the leading
    ``/``), ``/**`` (every node), or a key with ``*`` (one name token) and ``**`` (any number
    of them) matching the fully qualified name, e.g. ``/**/controller_node``.
    """
    if key in (name, full, full.lstrip('/'), '/**', '**'):
        return True
    return '*' in key and re.fullmatch(_wildcard(key), full) is not None

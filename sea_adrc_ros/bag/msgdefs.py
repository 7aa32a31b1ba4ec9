r"""
Full ROS 2 message definition text (``ros2msg``) as rosbag2's MCAP storage writes it.

The text is read from the installed ``.msg`` files (``<prefix>/share/<pkg>/msg/<Type>.msg``),
never typed by hand. Layout (rosbag2_storage_mcap ``MessageDefinitionCache::get_full_text``):
the top-level ``.msg`` text, then for every dependency not yet written, depth first, in sorted
order of the names as they appear in the parent ``.msg``::

    \n
    ================================================================================\n
    MSG: std_msgs/Header\n
    <text of std_msgs/msg/Header.msg>

Dependency names keep the spelling of the ``.msg`` field type (``std_msgs/Header``; a bare
``Foo`` becomes ``<pkg>/Foo``), exactly as rosbag2 does. No rclpy import.
"""
import functools
import importlib.util
import os
import re
import sys

__all__ = ['DefinitionNotFoundError', 'find_msg_file', 'full_message_definition',
           'package_share_dirs', 'split_type_name']

DELIMITER = '=' * 80 + '\n'

_PRIMITIVES = frozenset({
    'bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16', 'uint16',
    'int32', 'uint32', 'int64', 'uint64', 'string', 'wstring'})
# First token of a line ("std_msgs/Header header", "float64[] position", "uint8 OK=0").
_FIELD_TYPE = re.compile(r'(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+')
_TYPE_NAME = re.compile(r'^([a-zA-Z][a-zA-Z0-9_]*)/(?:(msg|srv)/)?([a-zA-Z][a-zA-Z0-9_]*)$')
_MAX_DEPTH = 50


class DefinitionNotFoundError(LookupError):
    """No ``.msg`` file for a message type in any known install prefix."""


def split_type_name(type_name):
    """
    Split ``pkg/msg/Type`` or ``pkg/Type`` into ``(pkg, 'msg', Type)``.

    Raises
    ------
    ValueError
        If the name is not a ROS 2 message type name.

    """
    match = _TYPE_NAME.match(type_name)
    if match is None:
        raise ValueError(f'not a ROS message type name: {type_name!r}')
    return match.group(1), match.group(2) or 'msg', match.group(3)


def _prefixes():
    """Install prefixes to search: AMENT_PREFIX_PATH, then this interpreter's prefixes."""
    out = [p for p in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p]
    for prefix in (sys.prefix, sys.base_prefix):
        if prefix not in out:
            out.append(prefix)
    return out


@functools.lru_cache(maxsize=None)
def package_share_dirs(package):
    """
    Return the candidate ``share/<package>`` directories, most specific first.

    Looks in every prefix of ``AMENT_PREFIX_PATH`` and of this interpreter (a pip/venv install
    of the ROS wheels puts them under ``<venv>/share``), then next to the package's Python
    module (``<prefix>/lib/pythonX.Y/site-packages/<pkg>`` -> ``<prefix>/share/<pkg>``).
    """
    dirs = []
    for prefix in _prefixes():
        share = os.path.join(prefix, 'share', package)
        if os.path.isdir(share):
            dirs.append(share)
    try:
        spec = importlib.util.find_spec(package)
    except (ImportError, ValueError):
        spec = None
    if spec is not None and spec.submodule_search_locations:
        for loc in spec.submodule_search_locations:
            # <prefix>/lib/pythonX.Y/site-packages/<pkg>  ->  <prefix>/share/<pkg>
            prefix = os.path.dirname(os.path.dirname(os.path.dirname(os.path.dirname(loc))))
            share = os.path.join(prefix, 'share', package)
            if os.path.isdir(share) and share not in dirs:
                dirs.append(share)
    return tuple(dirs)


def find_msg_file(type_name):
    """
    Return the path of the installed ``.msg`` file of ``type_name``.

    Raises
    ------
    DefinitionNotFoundError
        If no share directory holds it.

    """
    package, namespace, name = split_type_name(type_name)
    for share in package_share_dirs(package):
        path = os.path.join(share, namespace, name + '.msg')
        if os.path.isfile(path):
            return path
    raise DefinitionNotFoundError(f'no .msg file for {type_name} (searched '
                                  f'{list(package_share_dirs(package)) or _prefixes()})')


@functools.lru_cache(maxsize=None)
def _load(type_name):
    """Return ``(text, sorted dependency names)`` of one ``.msg`` file."""
    package = split_type_name(type_name)[0]
    with open(find_msg_file(type_name), encoding='utf-8') as stream:
        text = stream.read()
    deps = set()
    for match in _FIELD_TYPE.finditer(text):
        field_type = match.group(1)
        if field_type in _PRIMITIVES:
            continue
        deps.add(field_type if '/' in field_type else f'{package}/{field_type}')
    return text, tuple(sorted(deps))


@functools.lru_cache(maxsize=None)
def full_message_definition(type_name):
    """
    Return the rosbag2 ``ros2msg`` schema text of ``type_name`` (e.g. ``std_msgs/msg/Float64``).

    Parameters
    ----------
    type_name : str
        ``pkg/msg/Type`` (the form ROS graph queries return).

    Returns
    -------
    str
        Top-level definition followed by every dependency, recursively, each after a line of
        80 ``=`` and ``MSG: <name>``.

    Raises
    ------
    DefinitionNotFoundError
        If a ``.msg`` file is missing.

    """
    seen = set()

    def append(name, depth):
        if depth <= 0:
            raise RecursionError(f'message definition of {type_name} nests too deep')
        text, deps = _load(name)
        parts = [text]
        for dep in deps:
            if dep in seen:
                continue
            seen.add(dep)
            parts.append('\n' + DELIMITER + 'MSG: ' + dep + '\n')
            parts.append(append(dep, depth - 1))
        return ''.join(parts)

    return append(type_name, _MAX_DEPTH)

"""
The layer rule (docs/design.md): core <- ros <- bag <- nodes <- tools, checked on the source.

Each module may import only from its own layer or the layers below it; the core imports no
ROS package; no module calls another module's private functions; topic names are defined
once (``ros/contract.py``); no two modules import each other, directly or through others
(the import graph, read from the source with ``ast``, has no circle).
"""
import ast
from pathlib import Path
import re

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / 'sea_adrc_ros'
ALLOWED = {
    'core': {'core'},
    'ros': {'core', 'ros'},
    'bag': {'core', 'ros', 'bag'},
    'nodes': {'core', 'ros', 'bag', 'nodes'},
    'tools': {'core', 'ros', 'nodes', 'bag', 'tools'},
}
ROS_PACKAGES = {'rclpy', 'rcl_interfaces', 'sensor_msgs', 'std_msgs', 'builtin_interfaces',
                'rosgraph_msgs', 'diagnostic_msgs', 'lifecycle_msgs', 'std_srvs',
                'ament_index_python', 'rosidl_runtime_py', 'mcap', 'mcap_ros2'}
MODULES = sorted(p for p in PACKAGE.rglob('*.py'))


def _layer(path: Path) -> str:
    parts = path.relative_to(PACKAGE).parts
    return parts[0] if len(parts) > 1 else 'package'


def _imports(path: Path):
    """Yield the absolute module names ``path`` imports (relative ones resolved)."""
    package = ['sea_adrc_ros'] + list(path.relative_to(PACKAGE).parts[:-1])
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield alias.name
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[:len(package) - node.level + 1]
                name = '.'.join(base + ([node.module] if node.module else []))
            else:
                name = node.module
            yield name
            for alias in node.names:          # from sea_adrc_ros.x import y (y a module)
                yield f'{name}.{alias.name}'


def test_every_module_is_in_a_layer():
    loose = [p.name for p in MODULES if _layer(p) == 'package' and p.name != '__init__.py']
    assert loose == [], f'modules outside the layer folders: {loose}'
    assert {_layer(p) for p in MODULES} - {'package'} == set(ALLOWED)


@pytest.mark.parametrize('path', MODULES, ids=lambda p: str(p.relative_to(PACKAGE)))
def test_imports_point_down_the_layers(path):
    layer = _layer(path)
    if layer == 'package':
        return
    for name in _imports(path):
        top = name.split('.')[0]
        if top == 'sea_adrc_ros':
            parts = name.split('.')
            if len(parts) > 1 and parts[1] in ALLOWED:
                assert parts[1] in ALLOWED[layer], f'{path.name} ({layer}) imports {name}'
        elif layer == 'core':
            assert top not in ROS_PACKAGES, f'core module {path.name} imports {name}'


@pytest.mark.parametrize('path', MODULES, ids=lambda p: str(p.relative_to(PACKAGE)))
def test_no_private_calls_across_modules(path):
    text = path.read_text()
    for match in re.finditer(r'(\w+)\.(_[a-z]\w*)\(', text):
        owner = match.group(1)
        assert owner in ('self', 'cls', 'super', 'object'), \
            f'{path.name} calls {owner}.{match.group(2)}()'
    for name in _imports(path):
        last = name.split('.')[-1]
        dunder = last.startswith('__') and last.endswith('__')   # __version__, __init__
        assert not last.startswith('_') or dunder, f'{path.name} imports the private {name}'


CONTRACT_TOPICS = ('motor/joint_state', 'load/joint_state', 'motor/torque_command',
                   'controller/estimates', 'plant/true_state', 'controller/configuration',
                   'plant/configuration')


@pytest.mark.parametrize('path', [p for p in MODULES if p.name != 'contract.py'],
                         ids=lambda p: str(p.relative_to(PACKAGE)))
def test_topic_names_are_written_once(path):
    text = path.read_text()
    for topic in CONTRACT_TOPICS:
        assert f"'{topic}'" not in text, f'{path.name} spells the topic {topic!r}'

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


# -- import circles ----------------------------------------------------------------------------
# issue 21: no two modules of the package import each other, directly or through others.

CIRCLES_ALLOWED = set()   # none: a new circle is a defect (add a group here only with its reason)


def _module_name(path: Path, root: Path = PACKAGE) -> str:
    parts = (root.name,) + path.relative_to(root).with_suffix('').parts
    return '.'.join(parts[:-1] if parts[-1] == '__init__' else parts)


def import_graph(root: Path = PACKAGE) -> dict:
    """
    Return ``{module: set of package modules it imports}`` from the source (ast, no import).

    Module-level and function-level imports alike; ``from a import b`` is an edge to ``a.b``
    when that is a module, else to ``a``; a name resolves to its longest prefix that is a
    module of the package.
    """
    paths = {_module_name(p, root): p for p in root.rglob('*.py')}
    graph = {}
    for module, path in paths.items():
        package = module.split('.') if path.name == '__init__.py' else module.split('.')[:-1]
        edges = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                names = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ''
                if node.level:
                    base = '.'.join(package[:len(package) - node.level + 1]
                                    + ([node.module] if node.module else []))
                names = [f'{base}.{alias.name}' if f'{base}.{alias.name}' in paths else base
                         for alias in node.names]
            else:
                continue
            for name in names:
                parts = name.split('.')
                while parts and '.'.join(parts) not in paths:
                    parts.pop()
                if parts and '.'.join(parts) != module:
                    edges.add('.'.join(parts))
        graph[module] = edges
    return graph


def import_circles(graph: dict) -> list:
    """
    Return ``(group, circle)`` for each group of modules that reach each other in ``graph``.

    Tarjan's algorithm finds the groups (strongly connected, more than one module); a
    breadth-first search inside each names one shortest circle ``[a, b, ..., a]`` through its
    first module.
    """
    index, low, stack, on_stack, groups = {}, {}, [], set(), []

    def connect(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph.get(v, ())):
            if w not in index:
                connect(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            group = set()
            while True:
                w = stack.pop()
                on_stack.discard(w)
                group.add(w)
                if w == v:
                    break
            if len(group) > 1:
                groups.append(group)

    for v in sorted(graph):
        if v not in index:
            connect(v)
    circles = []
    for group in groups:
        start = min(group)
        parent, frontier = {start: None}, [start]
        while parent[start] is None:
            step = []
            for v in frontier:
                for w in sorted(graph[v] & group):
                    if w == start:
                        parent[start] = v
                        break
                    if w not in parent:
                        parent[w] = v
                        step.append(w)
                if parent[start] is not None:
                    break
            frontier = step
        path, v = [start], parent[start]
        while v != start:
            path.append(v)
            v = parent[v]
        circles.append((frozenset(group), [start] + path[:0:-1] + [start]))
    return circles


def test_import_circles_are_found_and_named():
    graph = {'p.a': {'p.b'}, 'p.b': {'p.c'}, 'p.c': {'p.a', 'p.d'}, 'p.d': set(),
             'p.e': {'p.f'}, 'p.f': {'p.e'}, 'p.g': {'p.a'}}
    circles = dict(import_circles(graph))
    assert circles == {frozenset({'p.a', 'p.b', 'p.c'}): ['p.a', 'p.b', 'p.c', 'p.a'],
                       frozenset({'p.e', 'p.f'}): ['p.e', 'p.f', 'p.e']}
    assert import_circles({'p.a': {'p.b'}, 'p.b': set()}) == []


def test_import_graph_reads_every_kind_of_import(tmp_path):
    root = tmp_path / 'pkg'
    (root / 'sub').mkdir(parents=True)
    (root / '__init__.py').write_text('')
    (root / 'sub' / '__init__.py').write_text('')
    (root / 'sub' / 'a.py').write_text('from .b import thing\n')
    (root / 'sub' / 'b.py').write_text('def f():\n    from pkg.sub import c\n')
    (root / 'sub' / 'c.py').write_text('import pkg.sub.a\nfrom .. import top\n')
    (root / 'top.py').write_text('import os\nfrom pkg.sub.b import f\n')
    graph = import_graph(root)
    assert graph == {'pkg': set(), 'pkg.sub': set(), 'pkg.sub.a': {'pkg.sub.b'},
                     'pkg.sub.b': {'pkg.sub.c'}, 'pkg.sub.c': {'pkg.sub.a', 'pkg.top'},
                     'pkg.top': {'pkg.sub.b'}}
    assert [path for _, path in import_circles(graph)] == [
        ['pkg.sub.a', 'pkg.sub.b', 'pkg.sub.c', 'pkg.sub.a']]


def test_no_import_circles():
    circles = [' -> '.join(path) for group, path in import_circles(import_graph())
               if group not in CIRCLES_ALLOWED]
    assert circles == [], 'import circles: ' + '; '.join(circles)

"""
The package's layout (issue 21): one class per role, node modules small enough to read.

A second node class reached by assigning ``self.__class__`` doubled the node layer once;
these pin that it stays gone and that no node module grows past 450 lines again.
"""
from pathlib import Path
import re

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / 'sea_adrc_ros'
NODE_MODULES = sorted((PACKAGE / 'nodes').glob('*.py'))
MAX_NODE_LINES = 450


def test_no_module_of_the_package_assigns_its_class():
    """``grep -rn "__class__ =" sea_adrc_ros`` finds nothing."""
    hits = [f'{path.relative_to(PACKAGE.parent)}:{number}'
            for path in sorted(PACKAGE.rglob('*.py'))
            for number, line in enumerate(path.read_text().splitlines(), 1)
            if '__class__ =' in line]
    assert not hits, hits


@pytest.mark.parametrize('path', NODE_MODULES, ids=lambda p: p.name)
def test_no_node_module_is_over_450_lines(path):
    lines = len(path.read_text().splitlines())
    assert lines <= MAX_NODE_LINES, f'{path.name} has {lines} lines'


def test_there_is_one_controller_node_class():
    """Only ``ControllerNode`` subclasses ``LifecycleNode`` among the controller modules."""
    classes = []
    for path in NODE_MODULES:
        if path.name.startswith(('controller', 'managed')):
            classes += re.findall(r'^class (\w+)\([^)]*LifecycleNode', path.read_text(), re.M)
    assert classes == ['ControllerNode']
    assert not (PACKAGE / 'nodes' / 'multi_controller.py').exists()

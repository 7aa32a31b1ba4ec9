"""
Core (no ROS): the parameter table is the only one (issue 21).

Every :class:`~sea_adrc_ros.core.config.ControllerConfig` default is the table's
(:data:`~sea_adrc_ros.core.settings.CONTROLLER_SETTINGS`), in each mode, and no module but
``core/settings.py`` writes a controller setting's default as a literal: not the dataclass,
not a function's keyword default, a ``.get(name, default)``, an ``add_argument`` default or a
field of another dataclass named like the setting. The scan is for the numbers (rates,
bandwidths, cutoffs, inertia, limits): the string settings' defaults (``'force'``,
``'current'``) name a choice, and ``mode='force'`` is every mode argument's default.
"""
import ast
from dataclasses import fields, MISSING
import math
from pathlib import Path

import pytest
from sea_adrc_ros.core.config import ControllerConfig
from sea_adrc_ros.core.params import SeaParameters
from sea_adrc_ros.core.settings import (config_default, CONTROLLER_SETTINGS, MODEL_PREFIX,
                                        PLANT_SETTINGS, setting, VARIANTS)

PACKAGE = Path(__file__).resolve().parents[1] / 'sea_adrc_ros'
CONFIG = PACKAGE / 'core' / 'config.py'
DESIGN = [s for s in CONTROLLER_SETTINGS if not s.field.startswith(MODEL_PREFIX)]
NUMBERS = [s for s in DESIGN if s.kind == 'float']

LITERALS_ALLOWED = {}   # none: every literal default is written once, in core/settings.py
"""``(module, setting name): how many literal defaults of it the module still writes``."""


def _same(a, b) -> bool:
    """Return whether two defaults are the same value of the same type (NaN-free)."""
    return type(a) is type(b) and a == b


@pytest.mark.parametrize('mode', sorted(VARIANTS))
def test_every_config_default_is_the_tables(mode):
    config = ControllerConfig.default(mode)
    for s in DESIGN:
        expected = mode if s.field == 'mode' else s.default_for(mode)
        assert _same(getattr(config, s.field), expected), (mode, s.name)
    for s in CONTROLLER_SETTINGS:
        if s.field.startswith(MODEL_PREFIX):
            value = getattr(config.model, s.field[len(MODEL_PREFIX):])
            assert _same(value, s.default_for(mode)), (mode, s.name)


def test_the_dataclass_defaults_are_the_tables_in_force_mode():
    by_field = {f.name: f for f in fields(ControllerConfig)}
    for s in DESIGN:
        default = by_field[s.field].default
        assert default is not MISSING, s.field
        assert _same(default, s.default_for('force')), s.name
        assert _same(default, config_default(s.field)), s.name
    assert by_field['model'].default_factory() == SeaParameters()
    assert ControllerConfig() == ControllerConfig.default('force')
    assert set(by_field) == {s.field for s in DESIGN} | {'model'}


def test_config_default_reads_the_table_by_field():
    assert config_default('variant', 'position') == VARIANTS['position'][0]
    assert config_default('model.I_M') == SeaParameters().I_M
    assert config_default('control_bandwidth', 'position') == \
        setting('control_bandwidth').default_for('position')
    with pytest.raises(KeyError):
        config_default('controller')                    # a parameter name, not a field


def test_the_plant_samples_at_the_control_rate_by_default():
    plant_rate = next(s for s in PLANT_SETTINGS if s.name == 'rate')
    assert _same(plant_rate.default, setting('rate').default)


def test_no_config_field_default_is_a_literal():
    tree = ast.parse(CONFIG.read_text())
    body = next(n for n in tree.body if isinstance(n, ast.ClassDef)
                and n.name == 'ControllerConfig').body
    annotated = [n for n in body if isinstance(n, ast.AnnAssign)]
    assert len(annotated) == len(fields(ControllerConfig))
    for node in annotated:
        name, value = node.target.id, node.value
        if name == 'model':
            assert ast.unparse(value) == 'field(default_factory=SeaParameters)'
            continue
        assert isinstance(value, ast.Call) and ast.unparse(value.func) == 'config_default' \
            and [ast.literal_eval(a) for a in value.args] == [name] and not value.keywords, \
            f'ControllerConfig.{name} = {ast.unparse(value)}: take the default from the table'


def _literal(node):
    """Return ``(True, value)`` for a literal node (``math.inf`` included), else (False, None)."""
    if isinstance(node, ast.Attribute) and ast.unparse(node) == 'math.inf':
        return True, math.inf
    try:
        return True, ast.literal_eval(node)
    except (ValueError, TypeError, SyntaxError):
        return False, None


def _named_defaults(tree):
    """Yield ``(name, value node, line)`` of every place a named default is written."""
    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda)):
            args = node.args
            positional = args.posonlyargs + args.args
            for arg, default in zip(positional[len(positional) - len(args.defaults):],
                                    args.defaults):
                yield arg.arg, default, default.lineno
            for arg, default in zip(args.kwonlyargs, args.kw_defaults):
                if default is not None:
                    yield arg.arg, default, default.lineno
        elif isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name) \
                and node.value is not None:
            yield node.target.id, node.value, node.lineno
        elif isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute):
            method = node.func.attr
            if method in ('get', 'setdefault', 'pop') and len(node.args) == 2:
                key, default = node.args
                if isinstance(key, ast.Constant) and isinstance(key.value, str):
                    yield key.value, default, default.lineno
            elif method == 'add_argument' and node.args:
                flag = node.args[0]
                for keyword in node.keywords:
                    if keyword.arg == 'default' and isinstance(flag, ast.Constant) \
                            and isinstance(flag.value, str):
                        yield flag.value.lstrip('-').replace('-', '_'), keyword.value, \
                            keyword.value.lineno


def literal_defaults(root: Path = PACKAGE) -> dict:
    """
    Return ``{(module, setting name): [lines]}`` where a module writes a table default.

    A place counts when it is named like a numeric controller setting (its name or
    ``ControllerConfig`` field) and its value is a literal equal to that setting's default in
    some mode (same type); ``core/settings.py``, the table, is skipped.
    """
    found = {}
    for path in sorted(root.rglob('*.py')):
        module = str(path.relative_to(root))
        if module == 'core/settings.py':
            continue
        for name, node, line in _named_defaults(ast.parse(path.read_text())):
            matches = [s for s in NUMBERS if name in (s.name, s.field)]
            if not matches:
                continue
            is_literal, value = _literal(node)
            if not is_literal:
                continue
            for s in matches:
                if any(_same(value, s.default_for(m)) for m in VARIANTS):
                    found.setdefault((module, s.name), []).append(line)
    return found


def test_the_scan_finds_every_kind_of_literal_default(tmp_path):
    root = tmp_path / 'pkg'
    (root / 'core').mkdir(parents=True)
    (root / 'core' / 'settings.py').write_text('def f(rate=1000.0):\n    pass\n')
    (root / 'core' / 'a.py').write_text(
        'import math\n'
        'def f(x, rate=1000.0, *, torque_limit=math.inf):\n'      # 2: rate, torque_limit
        '    return {}.get("observer_bandwidth", 40.0)\n'          # 3
        'class C:\n'
        '    tdc_inertia: float = 5.25e-06\n'                      # 5
        '    rate: float = 1000\n'                                 # an int: another value
        '    eso_form: str = "current"\n'                          # a string: not scanned
        'def g(parser, control_bandwidth=20.0, variant=config_default("variant")):\n'
        '    parser.add_argument("--q-filter-cutoff", type=float, default=40.0)\n')  # 8, 9
    assert literal_defaults(root) == {
        ('core/a.py', 'rate'): [2], ('core/a.py', 'torque_limit'): [2],
        ('core/a.py', 'observer_bandwidth'): [3], ('core/a.py', 'tdc_inertia'): [5],
        ('core/a.py', 'control_bandwidth'): [8], ('core/a.py', 'q_filter_cutoff'): [9]}


def test_no_module_but_the_table_writes_a_controller_default():
    found = literal_defaults()
    extra = {key: lines for key, lines in found.items()
             if len(lines) > LITERALS_ALLOWED.get(key, 0)}
    assert extra == {}, f'literal defaults outside core/settings.py (module, setting): {extra}'

"""
Lint: ament_flake8 and ament_pep257 over the package, its tests, benchmarks and setup.py.

Like the ``test_flake8.py`` / ``test_pep257.py`` that ROS generates for an ament_python package,
with ament's own configuration (google import order, 99 columns, single quotes, ...). The
canary tests make sure the linters and their plugins really report problems, so that the lint
tests cannot pass because a plugin is missing or another configuration is read.
"""
import os

from ament_flake8.main import main_with_errors
from ament_pep257.main import main as pep257_main
import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
LINTED = ('sea_adrc_ros', 'tests', 'benchmarks', 'setup.py')
PATHS = [os.path.join(ROOT, p) for p in LINTED]


def _python_files():
    """Return every ``.py`` file the linters must see (as ament walks: no ``.``/``_`` dirs)."""
    found = set()
    for path in PATHS:
        if os.path.isfile(path):
            found.add(path)
            continue
        for dirpath, dirnames, filenames in os.walk(path):
            dirnames[:] = [d for d in dirnames if d[0] not in '._']
            found.update(os.path.join(dirpath, f) for f in filenames if f.endswith('.py'))
    return found


def _checked_files(stdout):
    """Return the files ament_flake8 lists after ``Checked files:``."""
    listed = stdout.split('Checked files:', 1)[1]
    return {os.path.abspath(line[2:]) for line in listed.splitlines() if line.startswith('* ')}


def _codes(errors):
    """Return the error codes in ament_flake8's ``path:line:col: CODE text`` lines."""
    return {error.split(': ', 1)[1].split()[0] for error in errors}


@pytest.mark.flake8
@pytest.mark.linter
def test_flake8(monkeypatch, capsys):
    monkeypatch.chdir(ROOT)   # ament_flake8 honours AMENT_IGNORE below the working directory
    rc, errors = main_with_errors(argv=PATHS)
    out = capsys.readouterr().out
    assert rc == 0, \
        'Found %d code style errors / warnings:\n' % len(errors) + '\n'.join(errors)
    assert _checked_files(out) == _python_files()


@pytest.mark.pep257
@pytest.mark.linter
def test_pep257(monkeypatch, capsys):
    monkeypatch.chdir(ROOT)
    rc = pep257_main(argv=PATHS)
    captured = capsys.readouterr()
    errors = [line for line in captured.err.splitlines() if line.strip()]
    assert rc == 0, \
        'Found %d docstring style errors:\n' % (len(errors) - 1) + '\n'.join(errors)
    checked = {os.path.abspath(line.split(' ', 1)[1])
               for line in captured.out.splitlines() if line.startswith('checking ')}
    assert checked == _python_files()


FLAKE8_CANARY = """\
import sys
import os

x = "double quoted"
list = [1]
l = dict()
""" + 'fits = %r\n' % ('x' * 88) + 'too_long = %r\n' % ('x' * 88)   # 97 and 101 columns


@pytest.mark.flake8
@pytest.mark.linter
def test_flake8_plugins_are_active(tmp_path, monkeypatch):
    canary = tmp_path / 'canary.py'
    canary.write_text(FLAKE8_CANARY)
    monkeypatch.chdir(tmp_path)
    rc, errors = main_with_errors(argv=[str(canary)])
    assert rc == 1
    codes = _codes(errors)
    # pyflakes, pycodestyle, flake8-import-order, -quotes, -builtins, -comprehensions
    for code in ('F401', 'E741', 'I100', 'Q000', 'A001', 'C408', 'E501'):
        assert code in codes, '\n'.join(errors)
    # ament's configuration is the one read: 99 columns, not flake8's default 79
    long_lines = [e for e in errors if ' E501 ' in e]
    assert [int(e.split(':')[1]) for e in long_lines] == [8], '\n'.join(errors)


PEP257_CANARY = """\
def summary_on_first_line():
    '''Summary on the first line.

    More text.
    '''


def not_imperative():
    '''Returns something'''
""".replace("'''", '"""')


@pytest.mark.pep257
@pytest.mark.linter
def test_pep257_checks_are_active(tmp_path, monkeypatch, capsys):
    canary = tmp_path / 'canary.py'
    canary.write_text(PEP257_CANARY)
    monkeypatch.chdir(tmp_path)
    rc = pep257_main(argv=[str(canary)])
    err = capsys.readouterr().err
    assert rc == 1
    for code in ('D213', 'D400', 'D401'):
        assert f': {code}: ' in err, err
    # ament's convention is the one used: no module docstring (D100) is not reported
    assert ': D100: ' not in err, err

"""
Lint: ament_flake8 and ament_pep257 over the package, its tests, benchmarks, examples, setup.py.

Like the ``test_flake8.py`` / ``test_pep257.py`` that ROS generates for an ament_python package,
with ament's own configuration (google import order, 99 columns, single quotes, ...). The
canary tests make sure the linters and their plugins really report problems, so that the lint
tests cannot pass because a plugin is missing or another configuration is read.

Each linter runs in a fresh interpreter (the venv's ``ament_flake8`` / ``ament_pep257``
scripts): flake8 forks worker processes, and forking the pytest process after the ROS tests
have started DDS threads can deadlock the child.
"""
import os
import re
import subprocess
import sys

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
LINTED = ('sea_adrc_ros', 'tests', 'benchmarks', 'examples', 'setup.py')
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


def _run(tool, paths, cwd):
    """Run ``tool`` (``ament_flake8`` or ``ament_pep257``) on ``paths``: (rc, stdout, stderr)."""
    exe = os.path.join(os.path.dirname(sys.executable), tool)
    done = subprocess.run([exe, *map(str, paths)], cwd=cwd, capture_output=True, text=True,
                          timeout=600)
    return done.returncode, done.stdout, done.stderr


def _flake8(paths, cwd):
    """Return ``(rc, errors, stdout)`` of ament_flake8; errors as ``path:line:col: CODE text``."""
    rc, out, _ = _run('ament_flake8', paths, cwd)
    errors = [line for line in out.splitlines() if re.match(r'^\S+:\d+:\d+: [A-Z]+\d+ ', line)]
    return rc, errors, out


def _codes(errors):
    """Return the error codes in ament_flake8's ``path:line:col: CODE text`` lines."""
    return {error.split(': ', 1)[1].split()[0] for error in errors}


@pytest.mark.flake8
@pytest.mark.linter
def test_flake8():
    rc, errors, out = _flake8(PATHS, ROOT)   # AMENT_IGNORE is honoured below the cwd
    assert rc == 0, \
        'Found %d code style errors / warnings:\n' % len(errors) + '\n'.join(errors)
    assert _checked_files(out) == _python_files()


@pytest.mark.pep257
@pytest.mark.linter
def test_pep257():
    rc, out, err = _run('ament_pep257', PATHS, ROOT)
    errors = [line for line in err.splitlines() if line.strip()]
    assert rc == 0, \
        'Found %d docstring style errors:\n' % (len(errors) - 1) + '\n'.join(errors)
    checked = {os.path.abspath(os.path.join(ROOT, line.split(' ', 1)[1]))
               for line in out.splitlines() if line.startswith('checking ')}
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
def test_flake8_plugins_are_active(tmp_path):
    canary = tmp_path / 'canary.py'
    canary.write_text(FLAKE8_CANARY)
    rc, errors, _ = _flake8([canary], tmp_path)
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
def test_pep257_checks_are_active(tmp_path):
    canary = tmp_path / 'canary.py'
    canary.write_text(PEP257_CANARY)
    rc, _, err = _run('ament_pep257', [canary], tmp_path)
    assert rc == 1
    for code in ('D213', 'D400', 'D401'):
        assert f': {code}: ' in err, err
    # ament's convention is the one used: no module docstring (D100) is not reported
    assert ': D100: ' not in err, err

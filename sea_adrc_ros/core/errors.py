"""
Errors a user can cause, and the one-line way every command reports them (docs/errors.md).

Every command-line tool and node ends on bad input with one line on stderr,
``PROG: error: WHAT``, where WHAT names the file or argument and what is wrong, and a non-zero
exit code. :class:`InputError` is the project's error for such input; the other documented
types (:data:`USER_ERRORS`) are the standard ones a reader or parser raises on a bad file.
:func:`run_cli` turns any of them into that line; anything else is a bug and keeps its
traceback.

This module imports only the standard library, so every layer may use it.
"""
import argparse
import os
import sys
from typing import Callable, Optional, Sequence

__all__ = ['EXIT_BAD_INPUT', 'InputError', 'USER_ERRORS', 'add_version_argument',
           'check_output_file', 'help_line', 'one_line', 'package_version', 'run_cli',
           'settings_epilog', 'without_ros_arguments']

EXIT_BAD_INPUT = 1
"""Exit code of a command that stopped on bad input (argparse's own usage errors exit 2)."""


class InputError(ValueError):
    """Bad user input (a file, an argument, a setting); ``str()`` is one line naming it."""


USER_ERRORS = (InputError, ValueError, OSError, EOFError, UnicodeDecodeError)
"""The documented error types a reader, loader or parser may raise on bad input."""


def one_line(error: BaseException) -> str:
    """``error`` as one line: its message with newlines folded, or its type if it has none."""
    text = ' '.join(str(error).split())
    return text or type(error).__name__


def package_version() -> str:
    """Return the installed package version (``sea_adrc_ros.__version__``)."""
    from sea_adrc_ros import __version__
    return __version__


def help_line(doc: str) -> str:
    """Return the first line of a module docstring as plain help text (no reST literals)."""
    return doc.strip().split('\n')[0].replace('``', '')


def without_ros_arguments(argv: Sequence[str]) -> list:
    """
    Return ``argv`` without its ROS arguments, as rcl splits them.

    ROS arguments run from each ``--ros-args`` to the next ``--`` (or the end); what remains
    is the program's own command line (``--help``, ``--version``).
    """
    out, in_ros = [], False
    for arg in argv:
        if arg == '--ros-args':
            in_ros = True
        elif in_ros and arg == '--':
            in_ros = False
        elif not in_ros:
            out.append(arg)
    return out


def settings_epilog(settings, title='parameters (--ros-args -p NAME:=VALUE)') -> str:
    """
    Return a ``--help`` epilog listing a node's parameters from its settings table.

    Parameters
    ----------
    settings : sequence of sea_adrc_ros.core.settings.Setting
        The node's rows of the one table (name, kind, unit, default, description).
    title : str
        The first line.

    """
    lines = [title + ':']
    for setting in settings:
        unit = f' [{setting.unit}]' if setting.unit else ''
        default = setting.default
        default = default('force') if callable(default) else default
        lines.append(f'  {setting.name}{unit} (default {default!r}): {setting.description}')
    return '\n'.join(lines)


def add_version_argument(parser: argparse.ArgumentParser) -> None:
    """Add ``--version`` printing ``PROG VERSION`` (the package version)."""
    parser.add_argument('--version', action='version',
                        version=f'{parser.prog} {package_version()}',
                        help='print the package version and exit')


def check_output_file(path, what='output', overwrite=True):
    """
    Check, before a run starts, that ``path`` can be written as a file.

    Parameters
    ----------
    path : str or os.PathLike
        The file to write (``--csv``, ``--plot``, ...).
    what : str
        How the message names it (the flag, e.g. ``'--csv'``).
    overwrite : bool
        An existing file may be replaced (else it is an error).

    Returns
    -------
    str
        ``path`` as a string.

    Raises
    ------
    InputError
        If ``path`` is empty or a folder, its folder does not exist or is a file, it
        exists and may not be replaced, or its folder is not writable.

    """
    path = os.fspath(path)
    if not path:
        raise InputError(f'{what}: empty path')
    if os.path.isdir(path):
        raise InputError(f'{what} {path}: is a folder, not a file')
    if os.path.lexists(path) and not overwrite:
        raise InputError(f'{what} {path}: exists (choose another name)')
    folder = os.path.dirname(os.path.abspath(path))
    if not os.path.exists(folder):
        raise InputError(f'{what} {path}: folder {os.path.dirname(path) or folder} does not '
                         'exist')
    if not os.path.isdir(folder):
        raise InputError(f'{what} {path}: {os.path.dirname(path)} is a file, not a folder')
    if not os.access(folder, os.W_OK | os.X_OK) or \
            (os.path.exists(path) and not os.access(path, os.W_OK)):
        raise InputError(f'{what} {path}: not writable')
    return path


def run_cli(prog: str, body: Callable[[], Optional[int]],
            errors: Sequence[type] = USER_ERRORS) -> int:
    """
    Run ``body()`` and turn a documented error into one line and exit code 1.

    Parameters
    ----------
    prog : str
        The command's name, the first word of the error line.
    body : callable
        Does the work; returns an exit code or None (0).
    errors : sequence of exception types
        The types reported as bad input; anything else propagates (a bug).

    Returns
    -------
    int
        ``body``'s exit code, 0 for None, :data:`EXIT_BAD_INPUT` on bad input.

    """
    try:
        code = body()
    except tuple(errors) as error:
        print(f'{prog}: error: {one_line(error)}', file=sys.stderr)
        return EXIT_BAD_INPUT
    except MemoryError:
        print(f'{prog}: error: out of memory (the run is larger than this machine)',
              file=sys.stderr)
        return EXIT_BAD_INPUT
    return 0 if code is None else int(code)

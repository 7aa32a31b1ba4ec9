"""
Errors a user can cause, and the one-line way every command reports them (docs/errors.md).

Every command-line tool and node ends on bad input with one line on stderr,
``PROG: error: WHAT``, where WHAT names the file or argument and what is wrong, and a non-zero
exit code. :class:`InputError` is the project's error for such input; the other documented
types (:data:`USER_ERRORS`) are the standard ones a reader or parser raises on a bad file.
:func:`run_cli` turns any of them into that line; anything else is a bug and keeps its
traceback. Every file a tool writes goes through :func:`output_file`, which writes it whole
or not at all and names it when the write fails (a full disk); a tool whose standard output
is closed early (``sea_bag info | head``) ends quietly with :data:`EXIT_STDOUT_CLOSED`.

This module imports only the standard library, so every layer may use it.
"""
import argparse
import contextlib
import os
import signal
import sys
import tempfile
from typing import Callable, Optional, Sequence

__all__ = ['EXIT_BAD_INPUT', 'EXIT_STDOUT_CLOSED', 'InputError', 'USER_ERRORS',
           'add_version_argument', 'check_output_file', 'help_line', 'one_line',
           'output_file', 'package_version', 'run_cli', 'settings_epilog',
           'without_ros_arguments', 'write_error', 'write_text']

EXIT_BAD_INPUT = 1
"""Exit code of a command that stopped on bad input (argparse's own usage errors exit 2)."""

EXIT_STDOUT_CLOSED = 128 + int(getattr(signal, 'SIGPIPE', 13))
"""
Exit code of a command whose standard output was closed before it finished (141).

What a shell reports for a program killed by SIGPIPE (``yes | head``), the Unix convention:
the output was cut short, so the command did not finish its work, and nothing is printed.
"""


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


def write_error(path, error: OSError, what='output', existed=False) -> InputError:
    """
    Return the one-line :class:`InputError` of a failed write of ``path``.

    Parameters
    ----------
    path : str or os.PathLike
        The file that was being written (as the user named it).
    error : OSError
        What the write raised (``ENOSPC``: a full disk, ``EDQUOT``, ``EIO``, ...).
    what : str
        How the message names the file (the flag, ``'--plot'``; ``''`` for the path only).
    existed : bool
        The file existed before (it keeps its previous content) or not (nothing was written).

    """
    reason = error.strerror or one_line(error)
    kept = 'it keeps its previous content' if existed else 'the file was not written'
    name = f'{what} {os.fspath(path)}' if what else os.fspath(path)
    return InputError(f'{name}: cannot write: {reason}; {kept}')


@contextlib.contextmanager
def output_file(path, what='output'):
    """
    Write ``path`` whole or not at all, and name it when the write fails.

    Yields a temporary path in the same folder with the same suffix (so a plotting library
    picks the format from it); when the block ends without an error the temporary file is
    renamed onto ``path`` (through a symlink, onto its target), so no reader ever sees a
    partial file and an existing file is replaced only by a complete one. If the block or
    the rename raises ``OSError`` (a full disk, a quota, an I/O error), the temporary file is
    removed and :func:`write_error` names ``path``. A closed standard output
    (``BrokenPipeError``) propagates as it is (:func:`run_cli`). A path that exists and is
    not a regular file (``/dev/stdout``, a FIFO) is written in place.

    Parameters
    ----------
    path : str or os.PathLike
        The file to write.
    what : str
        How a message names it (the flag: ``'--csv'``).

    Yields
    ------
    str
        The path to write to.

    Raises
    ------
    InputError
        If the file cannot be written (the message names ``path`` and the reason).

    """
    path = os.fspath(path)
    target = os.path.realpath(path)
    folder, name = os.path.split(target)
    stem, suffix = os.path.splitext(name)
    existed = os.path.exists(target)
    if existed and not os.path.isfile(target):   # /dev/stdout, a FIFO: written in place
        try:
            yield path
        except BrokenPipeError:
            raise
        except OSError as error:
            raise write_error(path, error, what, existed=False) from None
        return
    temporary = None
    try:
        handle, temporary = tempfile.mkstemp(prefix=f'.{stem}.', suffix=f'.partial{suffix}',
                                             dir=folder)
        os.close(handle)
        if existed:
            mode = os.stat(target).st_mode & 0o7777
        else:
            mask = os.umask(0)
            os.umask(mask)
            mode = 0o666 & ~mask
        os.chmod(temporary, mode)
        yield temporary
        os.replace(temporary, target)
        temporary = None
    except BrokenPipeError:
        raise
    except OSError as error:
        raise write_error(path, error, what, existed) from None
    finally:
        if temporary is not None:
            with contextlib.suppress(OSError):
                os.unlink(temporary)


def write_text(path, text: str, what='output') -> None:
    """Write ``text`` to ``path`` (UTF-8) through :func:`output_file`."""
    with output_file(path, what) as temporary:
        with open(temporary, 'w', encoding='utf-8') as stream:
            stream.write(text)


def _stdout_closed() -> int:
    """Point the standard output at /dev/null (no error at exit); return the exit code."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
    except (AttributeError, OSError, ValueError):   # no real file behind sys.stdout
        pass
    return EXIT_STDOUT_CLOSED


def _flush_stdout() -> None:
    """Flush the standard output; a failure other than a closed pipe names it."""
    try:
        sys.stdout.flush()
    except BrokenPipeError:
        raise
    except OSError as error:
        raise InputError(f'standard output: cannot write: {error.strerror or one_line(error)}') \
            from None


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
        ``body``'s exit code, 0 for None, :data:`EXIT_BAD_INPUT` on bad input,
        :data:`EXIT_STDOUT_CLOSED` (quietly) when the standard output was closed early, as
        by ``| head`` (a ``BrokenPipeError``, whatever ``errors`` says).

    """
    try:
        code = body()
        _flush_stdout()            # buffered output meets a closed pipe here, not at exit
    except BrokenPipeError:
        return _stdout_closed()
    except tuple(errors) as error:
        print(f'{prog}: error: {one_line(error)}', file=sys.stderr)
        return EXIT_BAD_INPUT
    except MemoryError:
        print(f'{prog}: error: out of memory (the run is larger than this machine)',
              file=sys.stderr)
        return EXIT_BAD_INPUT
    return 0 if code is None else int(code)

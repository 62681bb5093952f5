"""The one entry point behaviour of the command-line tools (``design``, ``demo``, ``identify``).

Bad input (a parameter, an option, a record, a file that cannot be written) is one line on
stderr, ``<program>: error: <reason>``, and exit code 2; a failure of the closed loop
(nodes that do not connect) is the same line with exit code 1; SIGINT is exit code 130.
When stdout's reader goes away (``design --csv - | head -3``) the tool ends quietly, as
Unix tools do, with :data:`BROKEN_PIPE`.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Callable

from ..config import ConfigError
from ..design import DesignError

#: Exit code when the reader of stdout has gone: that of a tool that SIGPIPE ended,
#: 128 + 13, which a shell only shows with ``set -o pipefail``.
BROKEN_PIPE = 141


def error_line(program: str, message: str) -> str:
    """Return ``program: error: message`` on one line (a YAML error spans several)."""
    return f'{program}: error: ' + ' '.join(line.strip() for line in message.splitlines())


def run_tool(program: str, run: Callable[[list], int], argv=None,
             bad_input: tuple = ()) -> int:
    """Return ``run(argv)``'s exit code, turning the failures into one line and a code.

    Parameters
    ----------
    program : str
        The tool's name, for its error lines.
    run : callable
        ``run(argv) -> exit code``, argv without the program name.
    argv : list of str, optional
        ``sys.argv[1:]`` by default.
    bad_input : tuple of exception types
        Raised for bad input besides :class:`ConfigError` and :class:`DesignError`.

    """
    argv = sys.argv[1:] if argv is None else argv
    try:
        return run(argv)
    except (ConfigError, DesignError, *bad_input) as exc:
        print(error_line(program, str(exc)), file=sys.stderr)
        return 2
    except BrokenPipeError:
        # Python would report the failed flush of stdout at exit: point it at /dev/null.
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
        return BROKEN_PIPE
    except OSError as exc:
        print(error_line(program, f'cannot write {exc.filename}: {exc.strerror}'),
              file=sys.stderr)
        return 2
    except RuntimeError as exc:
        print(error_line(program, str(exc)), file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f'{program}: interrupted', file=sys.stderr)
        return 130

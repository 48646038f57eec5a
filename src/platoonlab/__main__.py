"""``python -m platoonlab`` runs the command line.

The SIGINT guard is installed first, before the command line's own modules load (the
package's ``__init__`` loads nothing heavy), so Ctrl-C at any moment after Python has
started is one line and exit status 130.
"""

import sys

from platoonlab.interrupt import InterruptGuard

guard = InterruptGuard().install(program=True)
try:
    from platoonlab.cli import run_command
except BaseException:
    if not guard.fired:
        raise
    sys.exit(guard.report())
sys.exit(run_command(None, guard))

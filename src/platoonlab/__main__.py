"""``python -m platoonlab`` runs the command line.

Only :mod:`platoonlab.cli` (argparse and the error classes) is imported before
:func:`~platoonlab.cli.main` installs its SIGINT handling; the package's ``__init__`` loads
nothing heavy, and every command's modules load inside ``main``.
"""

import sys

from platoonlab.cli import main

sys.exit(main())

"""``python -m platoonlab`` runs the command line."""

import sys

from platoonlab.cli import main

sys.exit(main())

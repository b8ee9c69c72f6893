"""``python -m gear_env`` runs the ``gear-env`` command line."""

import sys

from gear_env.cli import main

sys.exit(main())

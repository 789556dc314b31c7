"""``python -m pmdyn``: the ``pmdyn`` command (:mod:`pmdyn.cli`)."""

import sys

from .cli import main

sys.exit(main())

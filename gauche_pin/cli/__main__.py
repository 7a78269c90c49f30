"""``python -m gauche_pin.cli``: the ``gauche-pin`` command line."""

import sys

from . import main

sys.exit(main())

"""``python -m drillmc``: the same as the ``drillmc`` command."""

import sys

from .cli import main

sys.exit(main())

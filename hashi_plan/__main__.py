"""``python -m hashi_plan``: the same as the ``hashi-plan`` console script."""

import sys

from hashi_plan.cli import main

sys.exit(main())

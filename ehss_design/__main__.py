"""``python -m ehss_design``: the same as the ``ehss-design`` command."""

import sys

from ehss_design.cli import main

sys.exit(main())

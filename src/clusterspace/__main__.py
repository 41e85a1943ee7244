"""``python -m clusterspace``: the ``clusterspace`` command."""

import sys

from clusterspace.cli import main

sys.exit(main())

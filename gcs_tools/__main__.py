"""``python -m gcs_tools``: the ``gcs`` command."""

import sys

from gcs_tools.cli import main

sys.exit(main())

"""``python -m manipctl.cli ARGS``: the ``manipctl`` command."""

import sys

from manipctl.cli.main import main

sys.exit(main())

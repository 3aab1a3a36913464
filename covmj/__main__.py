"""``python -m covmj``: the command line (same as the ``covmj`` script)."""

import sys

from covmj.cli import main

sys.exit(main())

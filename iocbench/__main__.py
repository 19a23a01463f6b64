"""``python -m iocbench``: the same as the ``iocbench`` command."""

import sys

from iocbench.cli import main

sys.exit(main())

"""``python -m vcrw_mj.cli``: the same as the ``vcrw`` command."""
import sys

from vcrw_mj.cli import main

sys.exit(main())

"""``python -m rarl_safe`` is the ``rarl-safe`` command."""

import sys

from rarl_safe.cli import main

sys.exit(main())

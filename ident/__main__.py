"""``python -m ident``: the same as the ``ident`` command."""

import sys

from ident.cli import main

sys.exit(main())

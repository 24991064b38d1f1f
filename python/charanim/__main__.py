"""``python -m charanim``: the ``charanim`` command."""

import sys

from charanim.cli import main

sys.exit(main())

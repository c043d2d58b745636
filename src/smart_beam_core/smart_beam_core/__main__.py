"""``python -m smart_beam_core`` is the ``smart-beam`` CLI."""

import sys

from .cli import main

sys.exit(main())

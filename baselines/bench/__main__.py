"""``python -m baselines.bench`` is ``soc-bench``."""

import sys

from baselines.bench.cli import main

sys.exit(main())

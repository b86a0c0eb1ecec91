"""``python -m benchmarks [--json FILE] [--quick] [--only NAME ...]``."""

import sys

from benchmarks.harness import cli

sys.exit(cli())

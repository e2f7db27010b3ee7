"""``python -m navsim_lite.cli``: what torchrun starts (``torchrun --nproc-per-node 2 -m navsim_lite.cli train ...``)."""

import sys

from navsim_lite.cli import main

sys.exit(main())

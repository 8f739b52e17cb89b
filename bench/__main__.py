"""`python -m bench` from a checkout: the same as `gaitspec bench` (bench/suite.py)."""

from __future__ import annotations

import sys

from .suite import main

sys.exit(main())

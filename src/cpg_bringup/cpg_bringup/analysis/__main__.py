"""`python -m cpg_bringup.analysis ...` is `cpg_analysis ...` (see cli.py)."""
import sys

from .cli import main

sys.exit(main())

"""`python -m vsr_mj.report SWEEP_DIR [--out DIR]` (see `vsr_mj.report.document.main`)."""

import sys

from vsr_mj.report.document import main

sys.exit(main())

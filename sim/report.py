"""``python -m sim.report``: tables, plots and paired tests of evaluation CSVs (``sim.eval.report``)."""

import sys

from sim.eval.report import main

if __name__ == "__main__":
    sys.exit(main())

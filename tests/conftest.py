import sys
from pathlib import Path

from iocbench.threads import set_single_thread_defaults

# One BLAS thread unless the user says otherwise: on 2 cores, multi-threaded OpenBLAS slowed the
# small dense solves of the methods 10x (the suite's parallelism is per process, not per BLAS call).
set_single_thread_defaults()

sys.path.insert(0, str(Path(__file__).parent))  # test helpers (report_fixtures) importable

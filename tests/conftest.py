import os
import sys
from pathlib import Path

# One BLAS thread unless the user says otherwise: on 2 cores, multi-threaded OpenBLAS slowed the
# small dense solves of the methods 10x (the suite's parallelism is per process, not per BLAS call).
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

sys.path.insert(0, str(Path(__file__).parent))  # test helpers (report_fixtures) importable

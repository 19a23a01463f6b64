"""``python -m iocbench.study.child CELL.pkl ROWS.pkl``: run one pickled cell, write its rows atomically."""
from __future__ import annotations

import os
import pickle
import sys
from pathlib import Path


def main(argv: list[str]) -> int:
    inp, out = argv
    from iocbench.study.cell import execute_cell
    rows = execute_cell(pickle.loads(Path(inp).read_bytes()))
    tmp = f"{out}.tmp"
    Path(tmp).write_bytes(pickle.dumps(rows))
    os.replace(tmp, out)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))

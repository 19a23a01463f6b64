"""``python -m iocbench.study.worker RFD WFD``: a persistent cell worker on two inherited pipe fds
(see :class:`iocbench.study.isolate.Worker`). It dies with the thread that started it
(:mod:`iocbench.study.parentdeath`), armed before anything heavy is imported."""

from __future__ import annotations

import os
import sys


def main(argv: list[str]) -> int:
    from iocbench.study.parentdeath import arm

    if not arm():
        return 1
    from iocbench.study.isolate import RETIRE, _Duplex, worker_main

    if worker_main(_Duplex(int(argv[0]), int(argv[1]))) == RETIRE:
        # an abandoned solver call still runs on a thread: exit without finalising the interpreter
        # (which would free the objects that call uses); the rows are written to the pipe already
        os._exit(0)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))

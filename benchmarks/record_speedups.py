"""Commit a speed-up measured by asv as a benchmark record (``results/reference/perf/<name>.json``), which
the documentation's performance page shows with its command (no number is typed into the docs).

    asv continuous --factor 1.5 -b "^bench_paper_cells" 8f902a8 HEAD
    python -m benchmarks.record_speedups paper_cells 8f902a8 HEAD --bench bench_paper_cells \
        --command 'asv continuous --factor 1.5 -b "^bench_paper_cells" 8f902a8 HEAD'

Reads the asv results of both commits (``.asv/results``, the latest run of each benchmark per commit)
and writes one row per benchmark case: the time at each commit [s] and the speed-up base / head, with
both commits' hashes, the machine, the load average before the run (given) and when the record was
written, and the command.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _commit(name: str) -> str:
    return subprocess.run(
        ["git", "rev-parse", name], cwd=ROOT, capture_output=True, text=True, check=True
    ).stdout.strip()


def record(name: str, base: str, head: str, bench: str, command: str, results: Path, load_before=None) -> Path:
    """Write ``results/reference/perf/<name>.json`` from the asv results of ``base`` and ``head``."""
    from iocbench.report import perf

    base_c, head_c = _commit(base), _commit(head)
    df = perf.load_results(results, [])
    table = perf.compare_commits(df, base_c, head_c, factor=1.5)
    table = table[table["benchmark"].str.startswith(bench) & (table["verdict"] != "n/a")]
    if table.empty:
        raise SystemExit(f"no {bench!r} time_* result of both {base} and {head} in {results}: run asv first")
    rows = [
        {
            "benchmark": r["benchmark"],
            "params": r["params"],
            f"{base}_s": round(float(r["base"]), 4),
            f"{head}_s": round(float(r["head"]), 4),
            "speedup": round(float(r["base"] / r["head"]), 2),
        }
        for _, r in table.sort_values(["benchmark", "params"]).iterrows()
    ]
    rec = {
        "measured_at": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
        "base": base_c[:10],
        "head": head_c[:10],
        "machine": f"{os.cpu_count()} cores, {platform.machine()}, Python {platform.python_version()}",
        "load_average_before_the_run": load_before,
        "load_average_when_recorded": round(os.getloadavg()[0], 2),
        "command": command,
        "rows": rows,
    }
    out = ROOT / "results" / "reference" / "perf" / f"{name}.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(rec, indent=1) + "\n")
    return out


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("name", help="record name (the file results/reference/perf/NAME.json)")
    ap.add_argument("base")
    ap.add_argument("head")
    ap.add_argument("--bench", required=True, help="benchmark name prefix, e.g. bench_paper_cells")
    ap.add_argument("--command", required=True, help="the asv command that measured both commits")
    ap.add_argument("--results", type=Path, default=ROOT / ".asv" / "results")
    ap.add_argument("--load-before", type=float, default=None, help="1-min load average before the asv run")
    args = ap.parse_args(argv)
    print(record(args.name, args.base, args.head, args.bench, args.command, args.results, args.load_before))


if __name__ == "__main__":
    main()

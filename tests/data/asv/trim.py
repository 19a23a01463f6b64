"""Rebuild a fixture: a trimmed copy of real asv 0.6 results.

    python tests/data/asv/trim.py .asv/results tests/data/asv/results            # `nox -s bench` output
    python tests/data/asv/trim.py .asv/results tests/data/asv/history --runs 3 --history

Keeps machine.json, the benchmarks listed in KEEP (or HISTORY_KEEP with --history; with their
benchmarks.json entries minus their source code) and at most the ``--runs`` newest result files
per machine (default 2), so tests read asv's real format (NaN = skipped, null = failed) without
depending on a local run. ``results/`` holds two in-place runs before and after the linear-time
KKT; ``history/`` three commits of a per-commit virtualenv run (`nox -s bench-history`).
"""

import argparse
import json
import shutil
from pathlib import Path

KEEP = {
    "bench_kkt.KKTAssembly.time_build_kkt",
    "bench_forward.ForwardSolve.time_solve",
    "bench_study.StudyCell.track_test_error",
    "bench_ttd.TTDSolvers.time_fit",
    "bench_ttd.TTDAcceptance.track_validation_error",
    "bench_ttd.TTDInnerSolve.time_inner_solve",
}
HISTORY_KEEP = {
    "bench_ttd.TTDSolvers.time_fit",
    "bench_kkt.KKTAssembly.time_build_kkt",
    "bench_fit.FitMethods.time_fit",
    "bench_scaling.TTDScaling.time_fit",
    "bench_threads.TTDThreads.track_default_threads_ratio",
    "bench_threads.TTDThreads.track_one_thread_fit_seconds",
    "bench_cli.ColdCLI.track_cli_cold_ratio",
    "bench_cli.ColdCLI.time_cli_fit_spioc",
}


def main(src: str, dst: str, runs: int = 2, keep=KEEP) -> None:
    src, dst = Path(src), Path(dst)
    if dst.exists():
        shutil.rmtree(dst)
    dst.mkdir(parents=True)
    meta = json.loads((src / "benchmarks.json").read_text())
    slim = {k: {f: v for f, v in meta[k].items() if f != "code"} for k in keep if k in meta}
    slim["version"] = meta.get("version", 2)
    (dst / "benchmarks.json").write_text(json.dumps(slim, indent=1, sort_keys=True))
    for machine in sorted(p for p in src.iterdir() if p.is_dir()):
        out = dst / machine.name
        out.mkdir()
        shutil.copy(machine / "machine.json", out / "machine.json")
        files = sorted(
            (p for p in machine.glob("*.json") if p.name != "machine.json"),
            key=lambda p: json.loads(p.read_text())["date"],
        )[-runs:]
        for run in files:
            d = json.loads(run.read_text())
            d["results"] = {k: v for k, v in d["results"].items() if k in keep}
            d["durations"] = {}
            d["requirements"], d["env_vars"] = {}, {}
            (out / run.name).write_text(json.dumps(d, sort_keys=True))


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("src")
    ap.add_argument("dst")
    ap.add_argument("--runs", type=int, default=2, help="newest result files kept per machine")
    ap.add_argument("--history", action="store_true", help="keep HISTORY_KEEP instead of KEEP")
    a = ap.parse_args()
    main(a.src, a.dst, a.runs, HISTORY_KEEP if a.history else KEEP)

"""Rebuild this fixture: a trimmed copy of real asv 0.6 results (`nox -s bench` output).

    python tests/data/asv/trim.py .asv/results tests/data/asv/results

Keeps machine.json, the benchmarks listed in KEEP (with benchmarks.json entries minus their source
code) and at most the two newest result files per machine, so tests/test_perf.py reads asv's real
format (NaN = skipped, null = failed) without depending on a local run.
"""

import json
import shutil
import sys
from pathlib import Path

KEEP = {
    "bench_kkt.KKTAssembly.time_build_kkt",
    "bench_forward.ForwardSolve.time_solve",
    "bench_study.StudyCell.track_test_error",
    "bench_ttd.TTDSolvers.time_fit",
    "bench_ttd.TTDAcceptance.track_validation_error",
    "bench_ttd.TTDInnerSolve.time_inner_solve",
}


def main(src: str, dst: str) -> None:
    src, dst = Path(src), Path(dst)
    if dst.exists():
        shutil.rmtree(dst)
    dst.mkdir(parents=True)
    meta = json.loads((src / "benchmarks.json").read_text())
    slim = {k: {f: v for f, v in meta[k].items() if f != "code"} for k in KEEP if k in meta}
    slim["version"] = meta.get("version", 2)
    (dst / "benchmarks.json").write_text(json.dumps(slim, indent=1, sort_keys=True))
    for machine in sorted(p for p in src.iterdir() if p.is_dir()):
        out = dst / machine.name
        out.mkdir()
        shutil.copy(machine / "machine.json", out / "machine.json")
        runs = sorted(
            (p for p in machine.glob("*.json") if p.name != "machine.json"),
            key=lambda p: json.loads(p.read_text())["date"],
        )[-2:]
        for run in runs:
            d = json.loads(run.read_text())
            d["results"] = {k: v for k, v in d["results"].items() if k in KEEP}
            d["durations"] = {}
            d["requirements"], d["env_vars"] = {}, {}
            (out / run.name).write_text(json.dumps(d, sort_keys=True))


if __name__ == "__main__":
    main(*sys.argv[1:3])

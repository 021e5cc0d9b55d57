"""Run the benchmark suite and write BENCHMARKS.md at the repository root.

Each benchmark runs in its own process, one after the other (never two at once: they
measure ratios on a shared machine), and writes its section; this script puts the sections
together under a header with the machine, the command and the date. Not part of the test
run. Needs the `bench` extra (stable-baselines3) for benchmark 1.

    .venv/bin/python tests/benchmarks/run_all.py [--only learner optimism envs sweep analysis before_after grid_preset ngoac_step calibration study_runs ant_reference time_shares] [--quick]

With --only, the other sections of an existing BENCHMARKS.md are kept. With --quick
(smoke-test sizes, not a measurement) the result goes to a temporary file instead, so a
smoke run never overwrites the measured numbers."""

from __future__ import annotations

import argparse
import datetime
import os
import re
import shlex
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from _common import ROOT, machine  # noqa: E402

BENCHMARKS = {  # name: (script, section heading prefix)
    "learner": ("bench_learner.py", "## 1."),
    "optimism": ("bench_optimism.py", "## 2."),
    "envs": ("envs_bench.py", "## 3."),
    "sweep": ("bench_sweep.py", "## 4."),
    "analysis": ("bench_analysis.py", "## 5."),
    "before_after": ("bench_before_after.py", "## 6."),
    "grid_preset": ("bench_grid_preset.py", "## 7."),
    "ngoac_step": ("bench_ngoac_step.py", "## 8."),
    "calibration": ("bench_calibration.py", "## 9."),
    "study_runs": ("bench_study_runs.py", "## 10."),
    "ant_reference": ("ant_reference.py", "## 11."),  # the section from committed curves (--train makes them)
    "time_shares": ("bench_time_shares.py", "## 12."),
    "baseline": ("bench_baseline.py", "## 13."),
}
OUT = ROOT / "BENCHMARKS.md"


def sections(text: str) -> dict[str, str]:
    found = {}
    for part in re.split(r"(?m)^(?=## )", text):
        for name, (_, head) in BENCHMARKS.items():
            if part.startswith(head):
                found[name] = part.strip()
    return found


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--only", nargs="+", choices=list(BENCHMARKS), default=list(BENCHMARKS))
    p.add_argument("--quick", action="store_true", help="smoke-test sizes (not a measurement)")
    args = p.parse_args()
    done = sections(OUT.read_text()) if OUT.exists() else {}
    command = " ".join(["python", "tests/benchmarks/run_all.py", *map(shlex.quote, sys.argv[1:])])
    durations = {}
    load_before = os.getloadavg()
    with tempfile.TemporaryDirectory() as tmp:
        for name in args.only:
            script, _ = BENCHMARKS[name]
            md = Path(tmp) / f"{name}.md"
            cmd = [sys.executable, str(HERE / script), "--markdown", str(md)] + (["--quick"] if args.quick else [])
            print(f"== {name}: {' '.join(cmd)}", flush=True)
            start = time.perf_counter()
            subprocess.run(cmd, check=True, cwd=HERE)
            durations[name] = time.perf_counter() - start
            done[name] = md.read_text().strip() + f"\n\n_Measured {datetime.date.today()} ({durations[name]:.0f} s)._"
    header = "\n".join(
        [
            "# Benchmarks",
            "",
            "Every figure is a ratio of times measured side by side in one process on the same machine "
            "(interleaved round by round, or back to back); the machines are shared and noisy, so absolute "
            "times are for reference only.",
            "",
            f"- Machine: {machine()}",
            f"- Command: `{command}`" + (" (quick: smoke-test sizes, not a measurement)" if args.quick else ""),
            f"- Date: {datetime.datetime.now(datetime.timezone.utc):%Y-%m-%d %H:%M} UTC",
            f"- Sections run by this command: {', '.join(args.only)}",
            f"- Load average (1, 5, 15 min) before / after: {' '.join(f'{x:.1f}' for x in load_before)} / "
            f"{' '.join(f'{x:.1f}' for x in os.getloadavg())} (other users' work on the same cores)",
        ]
    )
    body = [done[n] for n in BENCHMARKS if n in done]
    out = Path(tempfile.mkstemp(prefix="benchmarks-quick-", suffix=".md")[1]) if args.quick else OUT
    out.write_text(header + "\n\n" + "\n\n".join(body) + "\n")
    print(f"wrote {out}")


if __name__ == "__main__":
    main()

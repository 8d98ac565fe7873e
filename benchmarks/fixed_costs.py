"""What a warm ``toystar run params.toml`` costs outside its time loop: the whole
process's wall time, the time loop (summary.json compute_seconds) and their difference
(the interpreter, the imports, the set-up with numba's first load of the cached
kernels, the final outputs with matplotlib's import and the two figures), with the
parts the run reports; optionally side by side with another checkout, alternating.

    python benchmarks/fixed_costs.py [--base CHECKOUT] [--rounds 5] [--set KEY=VALUE ...]

Each checkout runs its own params.toml in a temporary folder of its own, once first
(numba's cache, the particle file), then once a round, the checkouts alternating;
every figure is a median over the rounds, and with --base the ratio is the median of
the rounds' ratios (outside the loop, now / base).
"""

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def run_once(checkout, folder, overrides):
    env = dict(os.environ, PYTHONPATH=str(Path(checkout).resolve()), MPLBACKEND="Agg")
    cmd = [sys.executable, "-m", "toystar", "run", "-q", "--overwrite", "params.toml"]
    for item in overrides:
        cmd += ["--set", item]
    t0 = time.perf_counter()
    subprocess.run(cmd, cwd=folder, env=env, check=True, stdout=subprocess.DEVNULL)
    whole = time.perf_counter() - t0
    summary = json.loads((Path(folder) / "output" / "summary.json").read_text())
    figures = summary.get("final_outputs_seconds", {})
    return {"whole": whole, "loop": summary["compute_seconds"], "outside": whole - summary["compute_seconds"],
            "set-up": summary.get("set_up_seconds", float("nan")),
            "final outputs": sum(figures.values()) if figures else float("nan")}


def measure(checkouts, rounds, overrides, work):
    folders = {}
    for label, checkout in checkouts.items():
        folders[label] = Path(work) / label
        folders[label].mkdir()
        shutil.copy(Path(checkout) / "params.toml", folders[label] / "params.toml")
        run_once(checkout, folders[label], overrides)  # the caches and the particle file
    runs = {label: [] for label in checkouts}
    for _ in range(rounds):
        for label, checkout in checkouts.items():
            runs[label].append(run_once(checkout, folders[label], overrides))
    return runs


def report(runs):
    lines = []
    for label, rs in runs.items():
        med = {what: statistics.median(r[what] for r in rs) for what in rs[0]}
        spread = [r["outside"] for r in rs]
        lines.append(f"{label}: whole process {med['whole']:.3f} s, time loop {med['loop']:.3f} s, outside the loop "
                     f"{med['outside']:.3f} s (rounds {min(spread):.3f}-{max(spread):.3f}); of which before the "
                     f"loop {med['set-up']:.3f} s, final outputs {med['final outputs']:.3f} s")
    if "base" in runs:
        ratios = [n["outside"] / b["outside"] for n, b in zip(runs["now"], runs["base"])]
        lines.append(f"outside the loop, now / base: median of the rounds' ratios {statistics.median(ratios):.3f} "
                     f"(rounds {min(ratios):.3f}-{max(ratios):.3f})")
    return "\n".join(lines)


def main(argv=None):
    parser = argparse.ArgumentParser(prog="python benchmarks/fixed_costs.py", description=__doc__.split("\n\n")[0])
    parser.add_argument("--checkout", default=".", help="the toystar checkout to time (default: .)")
    parser.add_argument("--base", help="a second checkout, timed alternately with the first")
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help="passed to toystar run (e.g. time.t_end=4)")
    args = parser.parse_args(argv)
    checkouts = {"now": args.checkout, **({"base": args.base} if args.base else {})}
    with tempfile.TemporaryDirectory(prefix="toystar-fixed-costs-") as work:
        runs = measure(checkouts, args.rounds, args.set, work)
    print(report(runs))
    return runs


if __name__ == "__main__":
    main()
    sys.exit(0)

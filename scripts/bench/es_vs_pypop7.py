#!/usr/bin/env python3
"""One generation (lambda = 10: ask, sphere on each candidate, tell) of each
large-scale ES, ours natively against PyPop7 0.0.82's class, side by side in
one run: the rounds alternate the two (and reverse their order each round),
so that a shared machine's load falls on both alike.

Ours: `target/release/examples/speed` (`cargo build --release -p rpsa-es
--example speed`), the registry's kind with lambda = 10 and its defaults, on 1
and 2 sampling threads, best of --repeats blocks of about 2e7 sampled
coordinates. PyPop7: `generations.pypop7_generation` (the loop body of the
class's `optimize`) in blocks of at least --seconds, best of --repeats. Both
start from a mean uniform in [-10, 10]^n with sigma = 20/3, run
4 + floor(3 ln n) + 1 generations untimed (LM-MA-ES's paths all in use by
then), and evaluate the sphere (ours in Rust, PyPop7's
`base_functions.sphere` in NumPy).

    .deps/venv-pypop7/bin/python scripts/bench/es_vs_pypop7.py \\
        [--kinds r1es,rmes,lmmaes,sepcmaes] [--dims 10000,100000,1000000] \\
        [--rounds 2] [--out results/throughput/es_vs_pypop7]

Writes OUT/rounds.jsonl (every measurement) and OUT/table.md (per kind and
n: the median over rounds of each side, and PyPop7's time over our faster
thread count's). Pause other jobs on the machine first.
"""
import argparse
import json
import math
import os
import platform
import statistics
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "scripts" / "reference" / "pypop7"))
from generations import pypop7_generation, time_block  # noqa: E402

LAM = 10
SIGMA0 = 20.0 / 3.0


def ours(binary, kind, dim, threads, repeats):
    out = subprocess.run(
        [binary, str(dim), ",".join(map(str, threads)), str(repeats), kind,
         str(warmup_generations(dim)), "--json"],
        check=True, capture_output=True, text=True).stdout
    return [json.loads(line) for line in out.splitlines() if line.strip()]


def warmup_generations(dim):
    """Generations run before timing, on both sides: LM-MA-ES uses
    min(t, m) of its m = 4 + floor(3 ln n) paths in generation t, so its
    generations cost their full price only from t = m on."""
    return 4 + int(3 * math.log(dim)) + 1


def pypop7(kind, dim, repeats, seconds):
    gen = pypop7_generation(kind, dim, SIGMA0, lam=LAM)
    for _ in range(warmup_generations(dim)):
        gen()
    return min(time_block(gen, seconds)[0] for _ in range(repeats))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--kinds", default="r1es,rmes,lmmaes,sepcmaes")
    ap.add_argument("--dims", default="10000,100000,1000000")
    ap.add_argument("--threads", default="1,2")
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--seconds", type=float, default=1.0)
    ap.add_argument("--binary", default=str(ROOT / "target" / "release" / "examples" / "speed"))
    ap.add_argument("--out", default=str(ROOT / "results" / "throughput" / "es_vs_pypop7"))
    args = ap.parse_args()
    threads = [int(t) for t in args.threads.split(",")]
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    with open(out / "rounds.jsonl", "w") as log:
        def record(row):
            rows.append(row)
            log.write(json.dumps(row) + "\n")
            log.flush()
            print(json.dumps(row), flush=True)

        record({"machine": platform.processor() or platform.machine(),
                "cpus": os.cpu_count(), "loadavg_before": os.getloadavg()[0]})
        for r in range(args.rounds):
            for kind in args.kinds.split(","):
                for dim in [int(d) for d in args.dims.split(",")]:
                    sides = ["ours", "pypop7"] if r % 2 == 0 else ["pypop7", "ours"]
                    for side in sides:
                        if side == "ours":
                            for m in ours(args.binary, kind, dim, threads, args.repeats):
                                record({"round": r, "side": "ours", "kind": kind, "dim": dim,
                                        "threads": m["threads"],
                                        "s_per_gen": m["seconds_per_generation"]})
                        else:
                            record({"round": r, "side": "pypop7", "kind": kind, "dim": dim,
                                    "threads": 1,
                                    "s_per_gen": pypop7(kind, dim, args.repeats, args.seconds)})
        record({"loadavg_after": os.getloadavg()[0]})

    lines = ["| kind | n | ours, " + " | ours, ".join(f"{t} thr (ms)" for t in threads)
             + " | PyPop7 (ms) | PyPop7 / ours (best) | per round |",
             "|---|---:|" + "---:|" * len(threads) + "---:|---:|---|"]
    meas = [r for r in rows if "side" in r]
    keys = sorted({(r["kind"], r["dim"]) for r in meas}, key=lambda k: (k[0], k[1]))
    summary = []
    for kind, dim in keys:
        def med(side, th=None):
            v = [r["s_per_gen"] for r in meas if r["kind"] == kind and r["dim"] == dim
                 and r["side"] == side and (th is None or r["threads"] == th)]
            return statistics.median(v)
        o = {t: med("ours", t) for t in threads}
        p = med("pypop7")
        best = min(o.values())
        per_round = []
        for r in range(args.rounds):
            ro = min(x["s_per_gen"] for x in meas if x["round"] == r and x["kind"] == kind
                     and x["dim"] == dim and x["side"] == "ours")
            rp = next(x["s_per_gen"] for x in meas if x["round"] == r and x["kind"] == kind
                      and x["dim"] == dim and x["side"] == "pypop7")
            per_round.append(rp / ro)
        summary.append({"kind": kind, "dim": dim, "ours_ms": {t: o[t] * 1e3 for t in threads},
                        "pypop7_ms": p * 1e3, "ratio": p / best, "per_round": per_round})
        lines.append(f"| {kind} | {dim:.0e} | " + " | ".join(f"{o[t] * 1e3:.3f}" for t in threads)
                     + f" | {p * 1e3:.3f} | {p / best:.1f}× | "
                     + ", ".join(f"{x:.1f}×" for x in per_round) + " |")
    (out / "table.md").write_text("\n".join(lines) + "\n")
    (out / "summary.json").write_text(json.dumps(summary, indent=1) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()

#!/usr/bin/env python3
"""Env steps per second of one run across MPI ranks against one process with
the same number of threads, alternated in one sitting (docs/distributed.md).

  scripts/bench/mpi_throughput.py --bin target/release/rpsa --reps 3 \
      --algo r1es --env Humanoid-v5 --steps 60000 --set es.r1es.lambda=64

A: mpirun -np NP (1 thread each); B: one process with NP threads (gradient
threads too). For each repeat prints both steps/s (from the run's
timing.jsonl: steps / wall seconds), their ratio A/B, the generations, and the
bytes rank 0 sent and received per generation; then the median ratio.
Pause other work on the machine (SIGSTOP) while it runs.
"""
import argparse, json, os, shutil, statistics, subprocess, sys, tempfile

p = argparse.ArgumentParser()
p.add_argument("--bin", default="target/release/rpsa")
p.add_argument("--np", type=int, default=2)
p.add_argument("--reps", type=int, default=3)
p.add_argument("--algo", default="r1es")
p.add_argument("--env", default="Humanoid-v5")
p.add_argument("--steps", type=int, default=60000)
p.add_argument("--seed", type=int, default=0)
p.add_argument("--set", action="append", default=[])
p.add_argument("--bind", default="none",
               help="mpirun --bind-to (Open MPI binds each of 2 ranks to one core by default)")
p.add_argument("--a-grad-threads", type=int, default=1,
               help="rank 0's gradient threads in A (the serving ranks sleep while it learns)")
a = p.parse_args()

def run(mpi, out):
    cmd = []
    threads = 1 if mpi else a.np
    if mpi:
        cmd = ["mpirun", "-np", str(a.np), "--oversubscribe", "--allow-run-as-root", "--bind-to", a.bind]
    cmd += [a.bin, "train", "--algo", a.algo, "--env", a.env, "--steps", str(a.steps),
            "--seed", str(a.seed), "--threads", str(threads), "--quiet", "--out", out,
            "--set", f"eval.every_steps={a.steps}",
            "--set", f"grad_threads={a.a_grad_threads if mpi else threads}"]
    for s in a.set:
        cmd += ["--set", s]
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    recs = [json.loads(l) for l in open(os.path.join(out, "timing.jsonl"))]
    last = recs[-1]
    sps = last["step"] / last["time/wall_s"]
    gens = len(recs)
    # Per generation in steady state: the median increase between records
    # (the run's start, with the ES state, and the evaluations aside).
    def per_gen(key):
        xs = [r.get(key, 0.0) for r in recs]
        d = [b - x for x, b in zip(xs, xs[1:])]
        return statistics.median(d) if d else 0.0
    sent, recv = per_gen("dist/bytes_sent"), per_gen("dist/bytes_received")
    grad = sum(r["time/gradient_s"] for r in recs) / last["time/wall_s"]
    return sps, gens, sent, recv, grad, open(os.path.join(out, "metrics.jsonl")).read()

tmp = tempfile.mkdtemp(prefix="mpi_bench_")
ratios = []
print(f"{a.algo} {a.env} {a.steps} steps, np {a.np} x 1 thread (--bind-to {a.bind}), rank 0 {a.a_grad_threads} gradient thread(s) (A) "
      f"vs 1 process x {a.np} threads (B), {' '.join(a.set)}")
for i in range(a.reps):
    order = [("A", True), ("B", False)] if i % 2 == 0 else [("B", False), ("A", True)]
    got = {}
    for name, mpi in order:
        out = os.path.join(tmp, f"{name}{i}")
        got[name] = run(mpi, out)
    (sa, g, sent, recv, grad_a, ma), (sb, _, _, _, grad_b, mb) = got["A"], got["B"]
    assert ma == mb, "metrics differ between the layouts"
    ratios.append(sa / sb)
    print(f"rep {i}: A {sa:9.0f} steps/s  B {sb:9.0f} steps/s  A/B {sa/sb:.3f}  "
          f"generations {g}  rank 0 sent {sent/1e3:.2f} kB/gen, received {recv/1e3:.2f} kB/gen (median)  "
          f"gradient share A {grad_a:.2f} B {grad_b:.2f}")
print(f"median A/B {statistics.median(ratios):.3f} over {len(ratios)} alternated repeats (metrics identical)")
shutil.rmtree(tmp)

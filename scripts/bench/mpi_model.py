#!/usr/bin/env python3
"""What more ranks can give a run, from its measured per-generation compute
and communication (docs/distributed.md). No MPI needed: it reads the
timing.jsonl and metrics.jsonl of runs trained on this machine.

  scripts/bench/mpi_model.py --es RUN_DIR --hybrid RUN_DIR [--alpha-us 2 --gbps 10]

Model of one generation on P ranks of c cores each (rank 0 coordinates):
  T(P) = T_serial + max(T_episodes / (P c), T_longest) + T_comm(P)
- T_episodes: CPU seconds of the generation's episodes (rollout_s x the
  threads of the measured run), spread over P c cores, but never below its
  longest episode (an episode is not split);
- T_serial: what every rank repeats or rank 0 does alone: the ES ask and
  tell, SAC's own episode, the gradient steps (gradient_s), evaluations;
- T_comm(P) = alpha (P + 3 lambda) + bytes / bandwidth: one batch message to
  each rank, then a request, an assignment and a result per episode (the
  bytes per generation as measured through rank 0, scaled to P ranks; for
  the hybrids the transitions dominate them).
"""
import argparse, json, os, statistics

p = argparse.ArgumentParser()
p.add_argument("--es", required=True, help="a pure-ES run (e.g. r1es Humanoid-v5, lambda 64)")
p.add_argument("--es-threads", type=int, default=2)
p.add_argument("--hybrid", required=True, help="a hybrid run (e.g. rpsa-rl Hopper-v5)")
p.add_argument("--hybrid-threads", type=int, default=1)
p.add_argument("--alpha-us", type=float, default=2.0, help="latency per message (InfiniBand ~2, Ethernet ~50)")
p.add_argument("--gbps", type=float, default=10.0, help="bandwidth into rank 0, GB/s")
p.add_argument("--cores", type=int, default=32, help="cores per node for the cluster columns")
p.add_argument("--bytes-per-episode", type=float, default=150.0,
               help="request + assignment + result of an ES episode, measured ~2.1+1.2 kB / 64 + seeds")
a = p.parse_args()

def load(d):
    t = [json.loads(l) for l in open(os.path.join(d, "timing.jsonl"))]
    m = [json.loads(l) for l in open(os.path.join(d, "metrics.jsonl"))]
    return t, m

def per_gen(t, m, threads, obs_act):
    gens = len(t)
    roll = statistics.mean(x["time/rollout_s"] for x in t) * threads
    serial = statistics.mean(x["time/es_update_s"] + x["time/gradient_s"] + x["time/sac_episode_s"]
                             + x["time/eval_s"] for x in t)
    wall = t[-1]["time/wall_s"] / gens
    lam = statistics.mean(x.get("es/lambda", 1) for x in m)
    steps = t[-1]["step"] / gens
    longest = roll / lam * 3.0  # an episode up to 3x the mean length (terminations)
    # the part of rollout_s that is the ask (every rank samples): not split
    return dict(gens=gens, roll=roll, serial=serial, wall=wall, lam=lam, steps=steps,
                longest=longest, bytes_tr=steps * obs_act * 8)

def model(g, P, c, extra_bytes):
    comm = a.alpha_us * 1e-6 * (P + 3 * g["lam"]) + (extra_bytes + P * 1000.0) / (a.gbps * 1e9)
    return g["serial"] + max(g["roll"] / (P * c), g["longest"]) + comm

es_t, es_m = load(a.es)
hy_t, hy_m = load(a.hybrid)
es = per_gen(es_t, es_m, a.es_threads, 0)
hy = per_gen(hy_t, hy_m, a.hybrid_threads, 11 * 2 + 3 + 2)  # Hopper: obs, next obs, action, reward, done
print(f"measured per generation: pure ES {es['wall']:.3f} s wall, {es['roll']:.3f} CPU s of episodes, "
      f"{es['serial']:.4f} s serial, lambda {es['lam']:.0f}, {es['steps']:.0f} steps")
print(f"                         hybrid  {hy['wall']:.3f} s wall, {hy['roll']:.3f} CPU s of episodes, "
      f"{hy['serial']:.3f} s serial (gradient steps), lambda {hy['lam']:.0f}, {hy['steps']:.0f} steps, "
      f"{hy['bytes_tr']/1e6:.2f} MB of transitions")
print(f"alpha {a.alpha_us} us, {a.gbps} GB/s into rank 0\n")
print("| ranks | pure ES, 1 core/rank | pure ES, %d cores/rank | hybrid, 1 core/rank | hybrid, %d cores/rank |" % (a.cores, a.cores))
print("|---|---|---|---|---|")
base_es = model(es, 1, 1, 0)
base_hy = model(hy, 1, 1, 0)
for P in [1, 2, 8, 64, 512]:
    eb = es["lam"] * a.bytes_per_episode
    row = [model(es, P, 1, eb), model(es, P, a.cores, eb), model(hy, P, 1, hy["bytes_tr"]),
           model(hy, P, a.cores, hy["bytes_tr"])]
    sp = [base_es / row[0], base_es / row[1], base_hy / row[2], base_hy / row[3]]
    print(f"| {P} | {sp[0]:.1f}x | {sp[1]:.1f}x | {sp[2]:.2f}x | {sp[3]:.2f}x |")
print(f"\nhybrid ceiling (serial gradient steps only): {base_hy / hy['serial']:.3f}x")

#!/usr/bin/env python3
"""Does RPSA's population size follow the rank differences it sees, or only their mean?
A shuffled-r null for the logged runs (REPORT.md, "RPSA's mechanism").

For each run with RPSA (its metrics.jsonl logs es/rpsa_r), take the observed sequence of rank
differences r (eq. 18, one per generation from the second on) and re-run eqs. 19-20 exactly as
crates/es/src/rpsa.rs `update` does:
    drive = r_star + r          (sign "noise_grows", the default)   or   r - r_star   ("literal")
    psi   = (1 - c_lambda) psi + c_lambda drive                     (eq. 19, psi_0 = 0)
    lam~  = clamp(lam~ exp(psi / d_lambda), lambda_min, lambda_max)  (eq. 20, lam~_0 = lambda_0)
    lambda = round(lam~)
with the constants of the run's config.toml ([es.lambda] with kind = "rpsa", or [es.r1es.rpsa] in
runs that predate it; lambda_min: the initial lambda,
lambda_max: 10 x the initial lambda, when not given). The replay of the observed order must give
the logged lambdas (es/lambda, es/lambda_next); the table says if it does not.

The null re-runs the same recursion on K random permutations of the same r values. It keeps r's
marginal distribution (its mean, spread and the number of generations) and breaks only its order.
In a real run a different lambda sequence would change the r that follow (and the number of
generations a step budget buys), so the null is not a model of another run: it asks whether lambda's
growth follows the ORDER of r, as a response to when the ranking gets noisy would, or only its mean,
which with r_star = 0.1 and the floor lambda_min gives a drift held up by the floor. An observed
mean lambda inside the null's 2.5-97.5% band says the order of r added nothing the mean did not.

It also sets r's mean and sd against the pure-noise null: two generations of i.i.d. fitness values,
ranked together (eqs. 16-18), under which E[r] = 0; its sd is computed by simulation for the run's own
(lambda_{t-1}, lambda_t) pairs (and for lambda = 10 in the header, about 0.26).

  python3 results/paper_grid/rpsa_null.py ROOT_OR_RUN_DIRS... [--steps N] [--perms K] [--seed S]
          [--out FILE.md] [--json FILE.json]
A ROOT is searched for run directories (a directory with config.toml and metrics.jsonl); runs
without es/rpsa_r are skipped. --steps N uses the generations whose last step is at or before N
(default: all). Rows are grouped by the path above the run's seed<k> directory. Standard library only.

Examples:
  python3 results/paper_grid/rpsa_null.py results/paper_grid/runs --steps 100000 \
      --out results/paper_grid/rpsa_null.md --json results/paper_grid/rpsa_null.json
  python3 results/paper_grid/rpsa_null.py results/noise_study/runs --steps 300000 \
      --out results/noise_study/rpsa_null.md"""
import argparse
import json
import math
import os
import random
import statistics
import sys
import tomllib


def load_jsonl(path):
    rows = []
    for line in open(path):
        if line.endswith("\n") and line.strip():
            rows.append(json.loads(line))
    return rows


def find_runs(paths):
    out = []
    for p in paths:
        if os.path.isfile(os.path.join(p, "metrics.jsonl")) and os.path.isfile(os.path.join(p, "config.toml")):
            out.append(p)
            continue
        for root, dirs, files in os.walk(p):
            dirs.sort()
            if "metrics.jsonl" in files and "config.toml" in files:
                out.append(root)
    return sorted(set(out))


def rpsa_table(cfg):
    """RPSA's settings in a run's config.toml, or None when lambda is fixed. Newer runs write
    `[es.lambda]` with `kind = "rpsa"` (or `kind = "fixed"`); older ones `[es.r1es.rpsa]`. As the
    trainer reads them, `[es.lambda]` wins where both are present."""
    es = cfg.get("es", {})
    lam = es.get("lambda")
    if isinstance(lam, dict):
        if lam.get("kind", "fixed") != "rpsa":
            return None
        return {k: v for k, v in lam.items() if k != "kind"}
    return es.get("r1es", {}).get("rpsa")


def rpsa_params(cfg, lambda0):
    r = rpsa_table(cfg)
    if r is None:
        return None
    return {
        "c_lambda": float(r.get("c_lambda", 1.0)),
        "r_star": float(r.get("r_star", 0.1)),
        "d_lambda": float(r.get("d_lambda", 1.0)),
        "lambda_min": int(r.get("lambda_min") or lambda0),
        "lambda_max": int(r.get("lambda_max") or 10 * lambda0),
        "sign": r.get("sign", "noise_grows"),
    }


def replay(p, lambda0, rs):
    """The lambdas the generations ran with. Generation 0 has no r and generation 1 runs with
    lambda_0 too; the r of generation t (t >= 1) sets the lambda of generation t + 1. Returns
    (used, nexts): used[t] for every generation, nexts[t - 1] = the lambda after generation t's r."""
    psi, lam_real = 0.0, float(lambda0)
    nexts = []
    for r in rs:
        drive = p["r_star"] + r if p["sign"] == "noise_grows" else r - p["r_star"]
        psi = (1.0 - p["c_lambda"]) * psi + p["c_lambda"] * drive
        lam_real = min(max(lam_real * math.exp(psi / p["d_lambda"]), p["lambda_min"]), p["lambda_max"])
        lam = int(math.floor(lam_real + 0.5))  # Rust's f64::round: half away from zero (lam_real > 0)
        nexts.append(min(max(lam, p["lambda_min"]), p["lambda_max"]))
    used = ([lambda0, lambda0] + nexts[:-1])[: len(rs) + 1]
    return used, nexts


def pure_noise_r(n_prev, n_cur, rng):
    """r of eqs. 16-18 for two generations of i.i.d. continuous values (no ties)."""
    vals = [(rng.random(), 0) for _ in range(n_prev)] + [(rng.random(), 1) for _ in range(n_cur)]
    vals.sort()
    s_prev = s_cur = 0.0
    for rank, (_, who) in enumerate(vals, start=1):
        if who:
            s_cur += rank
        else:
            s_prev += rank
    return 2.0 / (n_prev + n_cur) * (s_cur / n_cur - s_prev / n_prev)


def noise_sd(pairs, rng, draws):
    """sd of r under the pure-noise null for these (lambda_prev, lambda_cur) pairs, by simulation."""
    xs = [pure_noise_r(a, b, rng) for a, b in (pairs[rng.randrange(len(pairs))] for _ in range(draws))]
    return statistics.pstdev(xs), statistics.fmean(xs)


def quantile(xs, q):
    xs = sorted(xs)
    k = (len(xs) - 1) * q
    lo, hi = math.floor(k), math.ceil(k)
    return xs[lo] + (xs[hi] - xs[lo]) * (k - lo)


def analyse(run, steps, perms, rng, noise_draws):
    cfg = tomllib.load(open(os.path.join(run, "config.toml"), "rb"))
    m = [r for r in load_jsonl(os.path.join(run, "metrics.jsonl")) if r.get("es/lambda") is not None]
    if steps is not None:
        m = [r for r in m if r["step"] <= steps]
    if not any(r.get("es/rpsa_r") is not None for r in m):
        return None
    lambda0 = int(cfg.get("es", {}).get("r1es", {}).get("lambda") or m[0]["es/lambda"])
    p = rpsa_params(cfg, lambda0)
    if p is None:
        return None
    # generation 0 has no previous generation and logs r = null; every later one logs its r.
    rs = [r["es/rpsa_r"] for r in m[1:]]
    if any(x is None for x in rs):
        raise SystemExit(f"{run}: a generation after the first logs no es/rpsa_r")
    logged = [int(r["es/lambda"]) for r in m]
    logged_next = [r.get("es/lambda_next") for r in m[1:]]
    lams, nexts = replay(p, lambda0, rs)
    mismatch = sum(1 for a, b in zip(lams, logged) if a != b)
    mismatch += sum(1 for a, b in zip(nexts, logged_next) if b is not None and a != int(b))
    obs_mean, obs_final = statistics.fmean(lams), lams[-1]
    null_mean, null_final = [], []
    for _ in range(perms):
        sh = rs[:]
        rng.shuffle(sh)
        ls, _ = replay(p, lambda0, sh)
        null_mean.append(statistics.fmean(ls))
        null_final.append(ls[-1])
    pairs = list(zip(logged[:-1], logged[1:]))
    sd0, mean0 = noise_sd(pairs, rng, noise_draws) if pairs else (float("nan"), float("nan"))
    rank = (sum(1 for x in null_mean if x < obs_mean) + 0.5 * sum(1 for x in null_mean if x == obs_mean)) / perms
    return {
        "run": run,
        "gens": len(m),
        "step": m[-1]["step"],
        "params": p,
        "lambda0": lambda0,
        "replay_mismatches": mismatch,
        "r_mean": statistics.fmean(rs),
        "r_sd": statistics.stdev(rs) if len(rs) > 1 else float("nan"),
        "r_zero": sum(1 for x in rs if x == 0.0),
        "noise_r_sd": sd0,
        "noise_r_mean": mean0,
        "lambda_mean": obs_mean,
        "lambda_final": obs_final,
        "lambda_max_seen": max(lams),
        "null_mean_lo": quantile(null_mean, 0.025),
        "null_mean_mid": quantile(null_mean, 0.5),
        "null_mean_hi": quantile(null_mean, 0.975),
        "null_final_lo": quantile(null_final, 0.025),
        "null_final_mid": quantile(null_final, 0.5),
        "null_final_hi": quantile(null_final, 0.975),
        "null_rank": rank,
        "inside": quantile(null_mean, 0.025) <= obs_mean <= quantile(null_mean, 0.975),
    }


def group_of(run):
    parts = os.path.normpath(run).split(os.sep)
    return os.sep.join(parts[:-1]) if parts[-1].startswith("seed") else run


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("paths", nargs="+")
    ap.add_argument("--steps", type=int, default=None)
    ap.add_argument("--perms", type=int, default=1000)
    ap.add_argument("--seed", type=int, default=20240528)
    ap.add_argument("--noise-draws", type=int, default=20000)
    ap.add_argument("--out", default=None)
    ap.add_argument("--json", default=None)
    a = ap.parse_args()
    rng = random.Random(a.seed)
    runs = find_runs(a.paths)
    res = []
    for run in runs:
        x = analyse(run, a.steps, a.perms, random.Random(f"{a.seed}:{run}"), a.noise_draws)
        if x is not None:
            res.append(x)
    sd10, _ = noise_sd([(10, 10)], rng, 100000)
    closed10 = 2 / 20 * math.sqrt(20 * 21 / 12 * (1 / 10 + 1 / 10))
    lines = []
    w = lines.append
    cut = f"generations ending at or before step {a.steps}" if a.steps else "all logged generations"
    w(f"RPSA's lambda against a shuffled-r null (`results/paper_grid/rpsa_null.py`, {a.perms} permutations "
      f"of each run's r, seed {a.seed}; {cut}).\n")
    w(f"Pure-noise null (two generations of i.i.d. values ranked together, eqs. 16-18): E[r] = 0; at "
      f"lambda = 10 the simulated sd of r is {sd10:.3f} (closed form {closed10:.3f}).\n")
    w("Per group (mean over its runs; ranges are min-max over runs). *r mean, r sd*: the observed rank "
      "differences; *noise sd*: r's sd under the pure-noise null at the run's own population sizes; "
      "*mean lambda*: over the run's generations, observed and the null's 2.5-97.5% band (the mean over "
      "runs of each run's band ends); *inside*: runs whose observed mean lambda lies inside their own "
      "band; *rank*: where the observed mean lambda falls in its null (0.5 = the middle), mean over runs; "
      "*final lambda*: the last generation's, observed and the null band; *replay*: generations whose "
      "re-run lambda differs from the logged one (0 = eqs. 19-20 reproduced exactly).\n")
    w("| group | runs | c_lambda, r*, sign | gens | r mean | r sd | noise sd | mean lambda | null band (mean lambda) "
      "| inside | rank | final lambda | null band (final) | replay |")
    w("|---|---:|---|---:|---:|---|---:|---|---|---:|---:|---|---|---:|")
    groups = {}
    for x in res:
        groups.setdefault(group_of(x["run"]), []).append(x)
    fm = statistics.fmean
    for g, xs in groups.items():
        p = xs[0]["params"]
        col = lambda k: [x[k] for x in xs]
        w(f"| {g} | {len(xs)} | {p['c_lambda']:g}, {p['r_star']:g}, {p['sign']} | {fm(col('gens')):.1f} "
          f"| {fm(col('r_mean')):+.3f} | {fm(col('r_sd')):.3f} ({min(col('r_sd')):.2f}-{max(col('r_sd')):.2f}) "
          f"| {fm(col('noise_r_sd')):.3f} "
          f"| {fm(col('lambda_mean')):.1f} ({min(col('lambda_mean')):.1f}-{max(col('lambda_mean')):.1f}) "
          f"| {fm(col('null_mean_lo')):.1f}-{fm(col('null_mean_hi')):.1f} "
          f"| {sum(1 for x in xs if x['inside'])}/{len(xs)} | {fm(col('null_rank')):.2f} "
          f"| {fm(col('lambda_final')):.1f} ({min(col('lambda_final')):.0f}-{max(col('lambda_final')):.0f}) "
          f"| {fm(col('null_final_lo')):.1f}-{fm(col('null_final_hi')):.1f} "
          f"| {sum(col('replay_mismatches'))} |")
    w("\nPer run:\n")
    w("| run | gens | r mean | r sd | r = 0 | noise sd | mean lambda | null band | rank | final lambda | null band (final) |")
    w("|---|---:|---:|---:|---:|---:|---:|---|---:|---:|---|")
    for x in res:
        w(f"| {x['run']} | {x['gens']} | {x['r_mean']:+.3f} | {x['r_sd']:.3f} | {x['r_zero']} | {x['noise_r_sd']:.3f} "
          f"| {x['lambda_mean']:.1f} | {x['null_mean_lo']:.1f}-{x['null_mean_hi']:.1f} | {x['null_rank']:.2f} "
          f"| {x['lambda_final']} | {x['null_final_lo']:.0f}-{x['null_final_hi']:.0f} |")
    text = "\n".join(lines) + "\n"
    if a.out:
        open(a.out, "w").write(text)
    else:
        sys.stdout.write(text)
    if a.json:
        json.dump({"perms": a.perms, "seed": a.seed, "steps": a.steps, "noise_sd_lambda10": sd10,
                   "runs": res}, open(a.json, "w"), indent=1, sort_keys=True)


if __name__ == "__main__":
    main()

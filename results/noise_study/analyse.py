#!/usr/bin/env python3
"""The noise study (REPORT.md 4.4): R1-ES alone (fixed lambda = 10) against R1-ES + RPSA on
Hopper-v5 and Swimmer-v5 with Gaussian reward noise of sd sigma_r in {0, 1, 3} on every training
step (evaluations noise-free), 5 seeds x 300k steps, plus c_lambda = 0.1 and eq. 19's printed sign
at sigma_r = 3.

  python3 results/noise_study/analyse.py [--runs results/noise_study/runs]
          [--out results/noise_study/report.md] [--fig-dir results/noise_study]
          [--steps 300000] [--perms 1000] [--boot 10000] [--seed 20240528] [--summary]

Writes report.md, lambda_vs_noise.svg and returns_vs_noise.svg. Standard library only.

Per run:
- the final return: `eval/es_mean` (10 noise-free test episodes of the ES mean) of the evaluation
  at grid step 300000 (as `RunData::cut_at` of crates/results picks it: the last evaluation at a
  grid step <= 300000, or, if its step is below 300000, the next one standing for it);
- lambda over the run: the mean of `es/lambda` over the generations whose last step is <= 300000,
  and for RPSA runs the shuffled-r null of results/paper_grid/rpsa_null.py (eqs. 19-20 re-run on
  1000 permutations of the run's own r; its 2.5-97.5% band of the mean lambda), and r's mean and sd
  against the pure-noise null (E[r] = 0, sd simulated at the run's own population sizes).

Tests (5 seeds a cell): Welch's t test (t distribution through the regularised incomplete beta
function), the paired t test over seeds (fixed and RPSA runs of one seed share m0 and the first
generation, and the noise stream), and percentile bootstrap 95% CIs (seeded; the paired ones
resample seeds, the unpaired ones resample each group on its own). Holm over the two tasks where a
claim is made per task.
"""
import argparse
import json
import math
import os
import random
import statistics
import sys
import tomllib

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "paper_grid"))
import rpsa_null  # noqa: E402

ENVS = ["Hopper-v5", "Swimmer-v5"]
LEVELS = [0.0, 1.0, 3.0]
SEEDS = [0, 1, 2, 3, 4]
MAIN = {("fixed", 0.0): "fixed_s0", ("fixed", 1.0): "fixed_s1", ("fixed", 3.0): "fixed_s3",
        ("rpsa", 0.0): "rpsa_s0", ("rpsa", 1.0): "rpsa_s1", ("rpsa", 3.0): "rpsa_s3"}
EXTRA = ["rpsa_clambda0.1_s3", "rpsa_literal_s3"]
COMMAND = "`python3 results/noise_study/analyse.py`"


# ----------------------------------------------------------------------------------------------
# statistics

def betacf(a, b, x):
    """Continued fraction of the incomplete beta function (modified Lentz)."""
    tiny, eps = 1e-300, 3e-16
    qab, qap, qam = a + b, a + 1.0, a - 1.0
    c, d = 1.0, 1.0 - qab * x / qap
    d = tiny if abs(d) < tiny else d
    d = 1.0 / d
    h = d
    for m in range(1, 1000):
        m2 = 2 * m
        aa = m * (b - m) * x / ((qam + m2) * (a + m2))
        d = 1.0 + aa * d
        d = tiny if abs(d) < tiny else d
        c = 1.0 + aa / c
        c = tiny if abs(c) < tiny else c
        d = 1.0 / d
        h *= d * c
        aa = -(a + m) * (qab + m) * x / ((a + m2) * (qap + m2))
        d = 1.0 + aa * d
        d = tiny if abs(d) < tiny else d
        c = 1.0 + aa / c
        c = tiny if abs(c) < tiny else c
        d = 1.0 / d
        de = d * c
        h *= de
        if abs(de - 1.0) < eps:
            break
    return h


def betainc(a, b, x):
    """Regularised incomplete beta I_x(a, b)."""
    if x <= 0.0:
        return 0.0
    if x >= 1.0:
        return 1.0
    lbt = math.lgamma(a + b) - math.lgamma(a) - math.lgamma(b) + a * math.log(x) + b * math.log1p(-x)
    if x < (a + 1.0) / (a + b + 2.0):
        return math.exp(lbt) * betacf(a, b, x) / a
    return 1.0 - math.exp(lbt) * betacf(b, a, 1.0 - x) / b


def t_two_sided(t, df):
    """Two-sided p of Student's t with df degrees of freedom: I_{df/(df+t^2)}(df/2, 1/2)."""
    if not (math.isfinite(t) and df > 0):
        return float("nan")
    return betainc(df / 2.0, 0.5, df / (df + t * t))


def welch(x, y):
    """Welch's t test of mean(x) - mean(y): (diff, t, df, p)."""
    mx, my = statistics.fmean(x), statistics.fmean(y)
    vx, vy = statistics.variance(x) / len(x), statistics.variance(y) / len(y)
    d = mx - my
    if vx + vy == 0.0:
        return d, float("nan"), float("nan"), float("nan") if d == 0 else 0.0
    t = d / math.sqrt(vx + vy)
    df = (vx + vy) ** 2 / (vx ** 2 / (len(x) - 1) + vy ** 2 / (len(y) - 1))
    return d, t, df, t_two_sided(t, df)


def one_sample(ds, mu=0.0):
    """t test of mean(ds) = mu (the paired test on differences): (mean, t, df, p)."""
    m = statistics.fmean(ds)
    s = statistics.stdev(ds)
    if s == 0.0:
        return m, float("nan"), len(ds) - 1, float("nan") if m == mu else 0.0
    t = (m - mu) / (s / math.sqrt(len(ds)))
    return m, t, len(ds) - 1, t_two_sided(t, len(ds) - 1)


def percentile(xs, q):
    return rpsa_null.quantile(xs, q)


def boot_ci(stat, groups, n, seed, level=0.95):
    """Percentile bootstrap CI of stat(*resampled groups); each group resampled on its own."""
    rng = random.Random(seed)
    vals = []
    for _ in range(n):
        vals.append(stat(*[[g[rng.randrange(len(g))] for _ in g] for g in groups]))
    a = (1.0 - level) / 2.0
    return percentile(vals, a), percentile(vals, 1.0 - a)


def mean_diff(x, y):
    return statistics.fmean(x) - statistics.fmean(y)


def holm(ps):
    """Holm-adjusted p-values (NaN kept as NaN and left out of the family)."""
    idx = sorted((i for i, p in enumerate(ps) if p == p), key=lambda i: ps[i])
    m = len(idx)
    out = [float("nan")] * len(ps)
    run = 0.0
    for k, i in enumerate(idx):
        run = max(run, min(1.0, (m - k) * ps[i]))
        out[i] = run
    return out


# ----------------------------------------------------------------------------------------------
# data

def load_jsonl(path):
    return rpsa_null.load_jsonl(path)


def eval_at(evals, steps):
    """The evaluation standing for grid step `steps` (RunData::cut_at), or None."""
    keep = [e for e in evals if e["grid_step"] <= steps]
    if keep and keep[-1]["grid_step"] == steps:
        return keep[-1]
    if keep and keep[-1]["step"] >= steps:
        return keep[-1]
    rest = evals[len(keep):]
    return rest[0] if rest else None


def load_run(d, steps):
    cfg = tomllib.load(open(os.path.join(d, "config.toml"), "rb"))
    evals = load_jsonl(os.path.join(d, "eval.jsonl")) if os.path.isfile(os.path.join(d, "eval.jsonl")) else []
    for e in evals:
        e.setdefault("grid_step", e["step"])
    m = [r for r in load_jsonl(os.path.join(d, "metrics.jsonl")) if r.get("es/lambda") is not None]
    e = eval_at(evals, steps)
    done = e is not None and e["step"] >= steps and e["grid_step"] >= steps
    gens = [r for r in m if r["step"] <= steps]
    # how noisy the ranking is: a candidate's reward noise sd sigma_r sqrt(L) (L: the generation's mean
    # episode length, its steps over lambda) against its candidates' spread best_f - worst_f
    noise = float(cfg.get("reward_noise_std", 0.0))
    ratios, lens, prev = [], [], 0.0
    for r in gens:
        ln = (r["step"] - prev) / r["es/lambda"]
        prev = r["step"]
        lens.append(ln)
        spread = r["es/best_f"] - r["es/worst_f"]
        if spread > 0:
            ratios.append(noise * math.sqrt(ln) / spread)
    return {
        "dir": d,
        "cfg": cfg,
        "done": done,
        "last_step": evals[-1]["step"] if evals else 0,
        "final": e["eval/es_mean"] if done else float("nan"),
        "gens": len(gens),
        "lambda_mean": statistics.fmean(r["es/lambda"] for r in gens) if gens else float("nan"),
        "lambda_final": gens[-1]["es/lambda"] if gens else float("nan"),
        "sigma_final": gens[-1]["es/sigma"] if gens else float("nan"),
        "rpsa": rpsa_null.rpsa_table(cfg) is not None,
        "ep_len": statistics.fmean(lens) if lens else float("nan"),
        "noise_share": statistics.median(ratios) if ratios else float("nan"),
        "noise": float(cfg.get("reward_noise_std", 0.0)),
        "curve": [(x["grid_step"], x["eval/es_mean"]) for x in evals if x["grid_step"] <= steps],
    }


def fmt(x, d=1):
    if x != x:
        return "–"
    return f"{x:.{d}f}".replace("-", "−")


def fp(p):
    if p != p:
        return "–"
    return f"{p:.3f}" if p >= 0.001 else f"{p:.1e}"


def ms(xs, d=1):
    xs = [x for x in xs if x == x]
    if not xs:
        return "–"
    if len(xs) == 1:
        return fmt(xs[0], d)
    return f"{fmt(statistics.fmean(xs), d)} ± {fmt(statistics.stdev(xs), d)}"


# ----------------------------------------------------------------------------------------------
# figures (hand-written SVG)

def svg_panels(title, panels, ylabel, ymin, ymax, yticks, path, legend):
    """panels: list of (name, draw(x_of, y_of) -> list of svg strings)."""
    W, H = 380, 316
    ml, mr, mt, mb = 58, 14, 50, 46
    total_w = W * len(panels)
    out = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{total_w}" height="{H + 40}" '
           f'viewBox="0 0 {total_w} {H + 40}" font-family="sans-serif" font-size="12">',
           f'<rect width="{total_w}" height="{H + 40}" fill="white"/>',
           f'<text x="{total_w / 2}" y="16" text-anchor="middle" font-size="13">{title[0]}</text>',
           f'<text x="{total_w / 2}" y="31" text-anchor="middle" font-size="11">{title[1]}</text>']
    for k, (name, draw) in enumerate(panels):
        x0 = k * W + ml
        pw, ph = W - ml - mr, H - mt - mb

        def x_of(level, off=0.0, x0=x0, pw=pw):
            i = LEVELS.index(level)
            return x0 + pw * (i + 0.5) / len(LEVELS) + off

        def y_of(v, ph=ph):
            v = min(max(v, ymin), ymax)
            return mt + ph * (1.0 - (v - ymin) / (ymax - ymin))

        out.append(f'<rect x="{x0}" y="{mt}" width="{pw}" height="{ph}" fill="none" stroke="#444"/>')
        out.append(f'<text x="{x0 + pw / 2}" y="{mt - 6}" text-anchor="middle" font-size="13">{name}</text>')
        for t in yticks:
            y = y_of(t)
            out.append(f'<line x1="{x0}" x2="{x0 + pw}" y1="{y:.1f}" y2="{y:.1f}" stroke="#eee"/>')
            out.append(f'<text x="{x0 - 5}" y="{y + 4:.1f}" text-anchor="end">{t:g}</text>')
        for lv in LEVELS:
            out.append(f'<text x="{x_of(lv):.1f}" y="{mt + ph + 16}" text-anchor="middle">{lv:g}</text>')
        out.append(f'<text x="{x0 + pw / 2}" y="{mt + ph + 34}" text-anchor="middle">reward noise sd σ_r</text>')
        out.append(f'<text transform="translate({x0 - 42},{mt + ph / 2}) rotate(-90)" '
                   f'text-anchor="middle">{ylabel}</text>')
        out.extend(draw(x_of, y_of))
    lx = 10
    for color, label, kind in legend:
        if kind == "band":
            out.append(f'<rect x="{lx}" y="{H + 12}" width="12" height="12" fill="{color}" opacity="0.35"/>')
        elif kind == "line":
            out.append(f'<line x1="{lx}" x2="{lx + 14}" y1="{H + 18}" y2="{H + 18}" stroke="{color}" '
                       f'stroke-width="2" stroke-dasharray="5,3"/>')
        else:
            out.append(f'<circle cx="{lx + 6}" cy="{H + 18}" r="4" fill="{color}"/>')
        out.append(f'<text x="{lx + 18}" y="{H + 22}">{label}</text>')
        lx += 26 + 6.6 * len(label)
    out.append("</svg>")
    open(path, "w").write("\n".join(out) + "\n")


# ----------------------------------------------------------------------------------------------

def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--runs", default="results/noise_study/runs")
    ap.add_argument("--out", default="results/noise_study/report.md")
    ap.add_argument("--fig-dir", default="results/noise_study")
    ap.add_argument("--tasks", default="results/noise_study/tasks.tsv")
    ap.add_argument("--steps", type=int, default=300000)
    ap.add_argument("--perms", type=int, default=1000)
    ap.add_argument("--boot", type=int, default=10000)
    ap.add_argument("--seed", type=int, default=20240528)
    ap.add_argument("--summary", action="store_true", help="the key numbers as JSON on stderr")
    a = ap.parse_args()

    variants = list(MAIN.values()) + EXTRA
    R = {}  # (variant, env, seed) -> run
    missing = []
    for v in variants:
        for env in ENVS:
            for s in SEEDS:
                d = os.path.join(a.runs, v, env, "r1es", f"seed{s}")
                if not os.path.isfile(os.path.join(d, "metrics.jsonl")):
                    missing.append(f"{v}/{env}/seed{s} (absent)")
                    continue
                x = load_run(d, a.steps)
                if not x["done"]:
                    missing.append(f"{v}/{env}/seed{s} (at {x['last_step']:.0f} steps)")
                    continue
                if x["rpsa"]:
                    nl = rpsa_null.analyse(d, a.steps, a.perms, random.Random(f"{a.seed}:{d}"), 20000)
                    x["null"] = nl
                R[(v, env, s)] = x

    def runs(v, env):
        return [R[(v, env, s)] for s in SEEDS if (v, env, s) in R]

    def col(v, env, k):
        return [x[k] for x in runs(v, env)]

    def paired(v1, v2, env, k):
        ss = [s for s in SEEDS if (v1, env, s) in R and (v2, env, s) in R]
        return ss, [R[(v1, env, s)][k] - R[(v2, env, s)][k] for s in ss]

    L = []
    w = L.append
    w("# The noise study: RPSA where noise is the point\n")
    w(f"Made by {COMMAND} (defaults: `--runs results/noise_study/runs --steps {a.steps} --perms {a.perms} "
      f"--boot {a.boot} --seed {a.seed}`), from the runs of `scripts/noise_study/run.sh` "
      "(configs `configs/experiments/noise_study/*.toml`). R1-ES alone on Hopper-v5 and Swimmer-v5, "
      "λ fixed at 10 (*fixed*) or under RPSA (*rpsa*: c_λ = 1, r* = 0.1, λ_min = 10, λ_max = 100, "
      "sign noise_grows), Gaussian noise of sd σ_r on every training step's reward, noise-free "
      f"evaluations; 5 seeds × {a.steps // 1000}k steps. *Return*: the ES mean's noise-free test return "
      "(10 episodes) at 300k. Tests: Welch's t (t distribution via the regularised incomplete beta), "
      "the paired t over seeds (the fixed and RPSA runs of a seed share m0, the first generation and "
      f"the noise stream), percentile bootstrap 95% CIs ({a.boot} resamples, seeded). Holm over the two "
      "tasks where a claim is per task. With 5 seeds the percentile bootstrap is narrower than the t "
      "interval (it can exclude 0 where the t test gives p > 0.05); the verdicts rest on the t tests.\n")
    if missing:
        w("**Runs not in the analysis** (no evaluation at 300k): " + ", ".join(missing) + ".\n")
    else:
        w(f"All {len(R)} runs reached {a.steps} steps.\n")

    # ---------------------------------------------------------------- main table
    w("## Table 1. Return and λ per task, σ_r and rule\n")
    w(f"{COMMAND}. *Δ*: RPSA − fixed (mean over seeds); *p W*: Welch; *p pair*: paired t over seeds; "
      "*CI*: bootstrap 95% CI of the paired mean Δ. *mean λ*: per run over its generations, mean ± sd "
      "over seeds; *null band*: the shuffled-r null's 2.5-97.5% band of the mean λ, mean of the runs' "
      "band ends; *a/i/b*: runs whose observed mean λ lies above / inside / below their own band; "
      "*gens*: generations by 300k (mean).\n")
    w("| task | σ_r | fixed return | rpsa return | Δ | p W | p pair | CI (paired Δ) | fixed gens | rpsa gens "
      "| rpsa mean λ | null band | a/i/b | rpsa final λ |")
    w("|---|---:|---|---|---:|---:|---:|---|---:|---:|---|---|---|---|")
    q2 = {}
    for env in ENVS:
        for lv in LEVELS:
            f, r = MAIN[("fixed", lv)], MAIN[("rpsa", lv)]
            xf, xr = col(f, env, "final"), col(r, env, "final")
            if len(xf) < 2 or len(xr) < 2:
                continue
            d, t, df, pw = welch(xr, xf)
            ss, ds = paired(r, f, env, "final")
            _, _, _, pp = one_sample(ds) if len(ds) > 1 else (0, 0, 0, float("nan"))
            ci = boot_ci(statistics.fmean, [ds], a.boot, f"{a.seed}:q2:{env}:{lv}")
            q2[(env, lv)] = {"d": d, "pw": pw, "pp": pp, "ci": ci, "ds": dict(zip(ss, ds))}
            nl = [x["null"] for x in runs(r, env)]
            above = sum(1 for n in nl if n["lambda_mean"] > n["null_mean_hi"])
            below = sum(1 for n in nl if n["lambda_mean"] < n["null_mean_lo"])
            band = f"{fmt(statistics.fmean(n['null_mean_lo'] for n in nl))}-{fmt(statistics.fmean(n['null_mean_hi'] for n in nl))}"
            w(f"| {env} | {lv:g} | {ms(xf)} | {ms(xr)} | {fmt(d)} | {fp(pw)} | {fp(pp)} | {fmt(ci[0])} to {fmt(ci[1])} "
              f"| {fmt(statistics.fmean(col(f, env, 'gens')))} | {fmt(statistics.fmean(col(r, env, 'gens')))} "
              f"| {ms(col(r, env, 'lambda_mean'))} | {band} | {above}/{len(nl) - above - below}/{below} "
              f"| {ms(col(r, env, 'lambda_final'), 0)} |")
    w("")

    w("How noisy the ranking is (" + COMMAND + "): *episode length*: a generation's steps over λ, mean over "
      "generations and runs; *noise sd*: a candidate's return noise σ_r √L at that length; *noise / spread*: "
      "σ_r √L over the generation's best − worst fitness (as told, noise included), median over generations, "
      "then mean over runs (min-max). Were the candidates' returns noise alone it would be about "
      "1/3.08 = 0.32 at λ = 10 and 1/3.73 = 0.27 at λ = 20 (the expected range of 10 and 20 normal "
      "values, in sd).\n")
    w("| task | σ_r | rule | episode length | noise sd | noise / spread |")
    w("|---|---:|---|---:|---:|---|")
    for env in ENVS:
        for lv in LEVELS:
            for rule in ["fixed", "rpsa"]:
                xs = runs(MAIN[(rule, lv)], env)
                if not xs:
                    continue
                L_ = statistics.fmean(x["ep_len"] for x in xs)
                ns = [x["noise_share"] for x in xs]
                w(f"| {env} | {lv:g} | {rule} | {L_:.0f} | {lv * math.sqrt(L_):.1f} | {fmt(statistics.fmean(ns), 3)} "
                  f"({fmt(min(ns), 3)}-{fmt(max(ns), 3)}) |")
    w("")

    # ---------------------------------------------------------------- Q1
    w("## Q1. Does λ grow with the noise level beyond the shuffled null?\n")
    w(f"{COMMAND}. Per RPSA cell: r's mean and sd (mean over runs) against the pure-noise null (two "
      "generations of i.i.d. values ranked together: E[r] = 0, sd simulated at the run's own sizes); "
      "*p (r = 0)*: one-sample t of the runs' mean r against 0; *rank*: where the observed mean λ falls "
      "in its null (0.5 = the middle), mean over runs; *excess*: observed mean λ − the null's median, "
      "mean ± sd over runs; *replay*: generations whose re-run λ differs from the logged one.\n")
    w("| task | variant | σ_r | gens | r mean | p (r = 0) | r sd | pure-noise sd | mean λ | null band | a/i/b | rank | excess | replay |")
    w("|---|---|---:|---:|---:|---:|---:|---:|---|---|---|---:|---|---:|")
    allnull = []
    for env in ENVS:
        for v in [MAIN[("rpsa", lv)] for lv in LEVELS] + EXTRA:
            xs = runs(v, env)
            if not xs:
                continue
            nl = [x["null"] for x in xs]
            allnull.extend(nl)
            rm = [n["r_mean"] for n in nl]
            _, _, _, pr = one_sample(rm) if len(rm) > 1 else (0, 0, 0, float("nan"))
            above = sum(1 for n in nl if n["lambda_mean"] > n["null_mean_hi"])
            below = sum(1 for n in nl if n["lambda_mean"] < n["null_mean_lo"])
            ex = [n["lambda_mean"] - n["null_mean_mid"] for n in nl]
            band = f"{fmt(statistics.fmean(n['null_mean_lo'] for n in nl))}-{fmt(statistics.fmean(n['null_mean_hi'] for n in nl))}"
            w(f"| {env} | {v} | {xs[0]['noise']:g} | {fmt(statistics.fmean(n['gens'] for n in nl))} "
              f"| {fmt(statistics.fmean(rm), 3)} | {fp(pr)} | {fmt(statistics.fmean(n['r_sd'] for n in nl), 3)} "
              f"| {fmt(statistics.fmean(n['noise_r_sd'] for n in nl), 3)} | {ms([n['lambda_mean'] for n in nl])} "
              f"| {band} | {above}/{len(nl) - above - below}/{below} | {fmt(statistics.fmean(n['null_rank'] for n in nl), 2)} "
              f"| {ms(ex)} | {sum(n['replay_mismatches'] for n in nl)} |")
    n_all = len(allnull)
    k_above = sum(1 for n in allnull if n["lambda_mean"] > n["null_mean_hi"])
    k_below = sum(1 for n in allnull if n["lambda_mean"] < n["null_mean_lo"])
    # P(X >= k) for X ~ Binomial(n, 0.025): each run is above its own band with probability 2.5% under the null
    p_binom = sum(math.comb(n_all, j) * 0.025 ** j * 0.975 ** (n_all - j) for j in range(k_above, n_all + 1))
    w(f"\nOver all {n_all} RPSA runs: {k_above} above their band, {k_below} below "
      f"(P(≥ {k_above} above | null) = {fp(p_binom)}, binomial with 2.5% per run).\n")
    w(f"λ's trend across σ_r ({COMMAND}): per task, the per-run mean λ and the excess over the null "
      "median at σ_r = 3 against σ_r = 0 (RPSA, default constants): Welch, Holm over the two tasks, and "
      "a bootstrap 95% CI of the difference of means.\n")
    w("| task | measure | σ_r = 0 | σ_r = 1 | σ_r = 3 | Δ (3 − 0) | CI | p W | p Holm |")
    w("|---|---|---|---|---|---:|---|---:|---:|")
    trend_rows = []
    for meas in ["mean λ", "excess over null", "r mean"]:
        rows = []
        for env in ENVS:
            def vals(lv, env=env, meas=meas):
                xs = runs(MAIN[("rpsa", lv)], env)
                if meas == "mean λ":
                    return [x["lambda_mean"] for x in xs]
                if meas == "r mean":
                    return [x["null"]["r_mean"] for x in xs]
                return [x["null"]["lambda_mean"] - x["null"]["null_mean_mid"] for x in xs]
            v0, v3 = vals(0.0), vals(3.0)
            if len(v0) < 2 or len(v3) < 2:
                continue
            d, _, _, pw = welch(v3, v0)
            ci = boot_ci(mean_diff, [v3, v0], a.boot, f"{a.seed}:q1:{env}:{meas}")
            rows.append([env, meas, vals, d, ci, pw])
        ph = holm([r[5] for r in rows])
        for r, h in zip(rows, ph):
            env, meas, vals, d, ci, pw = r
            dd = 3 if meas == "r mean" else 1
            w(f"| {env} | {meas} | {ms(vals(0.0), dd)} | {ms(vals(1.0), dd)} | {ms(vals(3.0), dd)} | {fmt(d, dd)} "
              f"| {fmt(ci[0], dd)} to {fmt(ci[1], dd)} | {fp(pw)} | {fp(h)} |")
            trend_rows.append((env, meas, d, ci, pw, h))
    w("")

    # ---------------------------------------------------------------- Q2
    w("## Q2. Does RPSA's return hold up better as noise grows?\n")
    w(f"{COMMAND}. Per level, RPSA − fixed is in Table 1. *Interaction*: (RPSA − fixed at σ_r = 3) − "
      "(RPSA − fixed at σ_r = 0); *paired*: per seed, the two paired differences (seed k's four runs share "
      "m0), one-sample t and a bootstrap over seeds; *unpaired*: the four cells resampled on their own. "
      "*Drop*: return at σ_r = 0 − return at σ_r = 3 per rule (Welch, bootstrap CI). Holm over the two "
      "tasks.\n")
    w("| task | interaction (mean) | paired CI | paired p | paired p Holm | unpaired CI | drop, fixed | CI | p W "
      "| drop, rpsa | CI | p W |")
    w("|---|---:|---|---:|---:|---|---:|---|---:|---:|---|---:|")
    inter = []
    for env in ENVS:
        if (env, 0.0) not in q2 or (env, 3.0) not in q2:
            continue
        d0, d3 = q2[(env, 0.0)]["ds"], q2[(env, 3.0)]["ds"]
        ss = [s for s in SEEDS if s in d0 and s in d3]
        c = [d3[s] - d0[s] for s in ss]
        m, _, _, pc = one_sample(c)
        cip = boot_ci(statistics.fmean, [c], a.boot, f"{a.seed}:int:{env}")
        cells = [col(MAIN[(k, lv)], env, "final") for k, lv in
                 [("rpsa", 3.0), ("fixed", 3.0), ("rpsa", 0.0), ("fixed", 0.0)]]
        ciu = boot_ci(lambda r3, f3, r0, f0: mean_diff(r3, f3) - mean_diff(r0, f0), cells, a.boot,
                      f"{a.seed}:intu:{env}")
        drops = []
        for rule in ["fixed", "rpsa"]:
            x0, x3 = col(MAIN[(rule, 0.0)], env, "final"), col(MAIN[(rule, 3.0)], env, "final")
            dd, _, _, pd = welch(x0, x3)
            drops.append((dd, boot_ci(mean_diff, [x0, x3], a.boot, f"{a.seed}:drop:{env}:{rule}"), pd))
        inter.append([env, m, cip, pc, ciu, drops])
    ph = holm([r[3] for r in inter])
    for r, h in zip(inter, ph):
        env, m, cip, pc, ciu, drops = r
        r.append(h)
        w(f"| {env} | {fmt(m)} | {fmt(cip[0])} to {fmt(cip[1])} | {fp(pc)} | {fp(h)} | {fmt(ciu[0])} to {fmt(ciu[1])} | "
          + " | ".join(f"{fmt(dd)} | {fmt(ci[0])} to {fmt(ci[1])} | {fp(pd)}" for dd, ci, pd in drops) + " |")
    w("\nPer level, Holm over the two tasks on the Welch and paired p of RPSA − fixed:\n")
    w("| σ_r | task | Δ | p W | p W Holm | p pair | p pair Holm |")
    w("|---:|---|---:|---:|---:|---:|---:|")
    for lv in LEVELS:
        es = [env for env in ENVS if (env, lv) in q2]
        hw = holm([q2[(e, lv)]["pw"] for e in es])
        hp = holm([q2[(e, lv)]["pp"] for e in es])
        for e, a1, a2 in zip(es, hw, hp):
            q = q2[(e, lv)]
            q["hw"], q["hp"] = a1, a2
            w(f"| {lv:g} | {e} | {fmt(q['d'])} | {fp(q['pw'])} | {fp(a1)} | {fp(q['pp'])} | {fp(a2)} |")
    w("")

    # ---------------------------------------------------------------- Q3
    w("## Q3. Is the sign the project chose the one that helps? (σ_r = 3)\n")
    w(f"{COMMAND}. rpsa_s3 (noise_grows, c_λ = 1) against eq. 19's printed sign (rpsa_literal_s3) and "
      "against c_λ = 0.1 (rpsa_clambda0.1_s3); also each against fixed λ (fixed_s3). Δ = first − second; "
      "Welch and paired t over seeds, bootstrap CI of the paired Δ; Holm over the two tasks per "
      "comparison and measure.\n")
    w("| comparison | measure | task | first | second | Δ | CI (paired) | p W | p pair | p pair Holm |")
    w("|---|---|---|---|---|---:|---|---:|---:|---:|")
    comps = [("rpsa_s3", "rpsa_literal_s3"), ("rpsa_s3", "rpsa_clambda0.1_s3"),
             ("rpsa_literal_s3", "fixed_s3"), ("rpsa_clambda0.1_s3", "fixed_s3")]
    q3 = {}
    for v1, v2 in comps:
        for k, name in [("final", "return"), ("lambda_mean", "mean λ")]:
            if "fixed" in v2 and k == "lambda_mean":
                continue
            rows = []
            for env in ENVS:
                x1, x2 = col(v1, env, k), col(v2, env, k)
                if len(x1) < 2 or len(x2) < 2:
                    continue
                d, _, _, pw = welch(x1, x2)
                ss, ds = paired(v1, v2, env, k)
                _, _, _, pp = one_sample(ds) if len(ds) > 1 else (0, 0, 0, float("nan"))
                ci = boot_ci(statistics.fmean, [ds], a.boot, f"{a.seed}:q3:{v1}:{v2}:{env}:{k}") if len(ds) > 1 else (float("nan"),) * 2
                rows.append([env, x1, x2, d, ci, pw, pp, len(ds)])
            ph = holm([r[6] for r in rows])
            for r, h in zip(rows, ph):
                env, x1, x2, d, ci, pw, pp, n = r
                q3[(v1, v2, k, env)] = (d, ci, pw, pp, h, n)
                w(f"| {v1} − {v2} | {name} | {env} | {ms(x1)} | {ms(x2)} | {fmt(d)} | {fmt(ci[0])} to {fmt(ci[1])} "
                  f"| {fp(pw)} | {fp(pp)} | {fp(h)} |")
    w("")

    # ---------------------------------------------------------------- per run
    w("## Per run\n")
    w(f"{COMMAND}. *return*: ES mean at 300k; *mean λ* with the run's null band; *σ end*: σ of the last "
      "generation by 300k.\n")
    w("| variant | task | seed | return | gens | mean λ | null band | rank | final λ | r mean | r sd | σ end |")
    w("|---|---|---:|---:|---:|---:|---|---:|---:|---:|---:|---:|")
    for v in variants:
        for env in ENVS:
            for s in SEEDS:
                x = R.get((v, env, s))
                if x is None:
                    continue
                n = x.get("null")
                nb = f"{fmt(n['null_mean_lo'])}-{fmt(n['null_mean_hi'])}" if n else "–"
                w(f"| {v} | {env} | {s} | {fmt(x['final'])} | {x['gens']} | {fmt(x['lambda_mean'])} | {nb} "
                  f"| {fmt(n['null_rank'], 2) if n else '–'} | {x['lambda_final']:.0f} "
                  f"| {fmt(n['r_mean'], 3) if n else '–'} | {fmt(n['r_sd'], 3) if n else '–'} | {x['sigma_final']:.2e} |")
    w("")

    # ---------------------------------------------------------------- compute
    w("## Compute\n")
    w("From `results/noise_study/tasks.tsv` (`scripts/noise_study/run.sh`; each variant is 10 runs, "
      "one at a time, `--threads 1`; the machine's other jobs shared its 2 cores). Machine per run: "
      "`meta.json`.\n")
    w("| variant | runs | wall time (s) | start (UTC) | end (UTC) | rc |")
    w("|---|---:|---:|---|---|---:|")
    tot = 0
    if os.path.isfile(a.tasks):
        rows = [l.rstrip("\n").split("\t") for l in open(a.tasks) if l.strip()]
        for r in rows[1:]:
            v, par, st, en, wall, rc = r[:6]
            tot += int(wall)
            nrun = sum(1 for env in ENVS for s in SEEDS if (v, env, s) in R)
            w(f"| {v} | {nrun} | {wall} | {st} | {en} | {rc} |")
    isas = sorted({json.load(open(os.path.join(x["dir"], "meta.json")))["machine"]["isa"] for x in R.values()
                   if os.path.isfile(os.path.join(x["dir"], "meta.json"))})
    w(f"\nTotal {tot} s ({tot / 3600:.2f} h) for the variants listed; instruction set(s) in meta.json: "
      f"{', '.join(isas)}.\n")

    text = "\n".join(L) + "\n"
    open(a.out, "w").write(text)

    # ---------------------------------------------------------------- figures
    def lam_panel(env):
        def draw(x_of, y_of):
            o = [f'<line x1="{x_of(0.0, -51):.1f}" x2="{x_of(3.0, 51):.1f}" y1="{y_of(10):.1f}" y2="{y_of(10):.1f}" '
                 f'stroke="#777" stroke-width="2" stroke-dasharray="5,3"/>']
            series = [(MAIN[("rpsa", lv)], lv, 0.0, "#1f5fbf") for lv in LEVELS]
            series += [("rpsa_clambda0.1_s3", 3.0, 34.0, "#d07a00"), ("rpsa_literal_s3", 3.0, -34.0, "#2a9d3a")]
            for v, lv, off, color in series:
                xs = runs(v, env)
                for i, x in enumerate(xs):
                    n = x["null"]
                    cx = x_of(lv, off + (i - 2) * 6.0)
                    y1, y2 = y_of(n["null_mean_hi"]), y_of(n["null_mean_lo"])
                    o.append(f'<rect x="{cx - 2.5:.1f}" y="{y1:.1f}" width="5" height="{max(y2 - y1, 0.5):.1f}" '
                             f'fill="{color}" opacity="0.3"/>')
                    o.append(f'<circle cx="{cx:.1f}" cy="{y_of(n["lambda_mean"]):.1f}" r="3" fill="{color}"/>')
            return o
        return draw

    svg_panels(("RPSA's mean λ over the run against reward noise (5 seeds, 300k steps)",
                "points: each run's mean λ; bars: its shuffled-r null, 2.5-97.5%; dashed: fixed λ = 10"),
               [(env, lam_panel(env)) for env in ENVS], "mean λ over the run", 0, 100, [0, 10, 20, 40, 60, 80, 100],
               os.path.join(a.fig_dir, "lambda_vs_noise.svg"),
               [("#1f5fbf", "RPSA (c_λ = 1)", "dot"), ("#d07a00", "c_λ = 0.1", "dot"),
                ("#2a9d3a", "literal sign", "dot"), ("#1f5fbf", "null band", "band"), ("#777", "fixed λ = 10", "line")])

    def ret_panel(env):
        def draw(x_of, y_of):
            o = []
            series = [(MAIN[("fixed", lv)], lv, -22.0, "#555") for lv in LEVELS]
            series += [(MAIN[("rpsa", lv)], lv, 0.0, "#1f5fbf") for lv in LEVELS]
            series += [("rpsa_clambda0.1_s3", 3.0, 22.0, "#d07a00"), ("rpsa_literal_s3", 3.0, 44.0, "#2a9d3a")]
            for v, lv, off, color in series:
                xs = col(v, env, "final")
                if not xs:
                    continue
                cx = x_of(lv, off)
                if len(xs) > 1:
                    m, s = statistics.fmean(xs), statistics.stdev(xs)
                    o.append(f'<line x1="{cx:.1f}" x2="{cx:.1f}" y1="{y_of(m + s):.1f}" y2="{y_of(m - s):.1f}" '
                             f'stroke="{color}" stroke-width="2"/>')
                    o.append(f'<line x1="{cx - 7:.1f}" x2="{cx + 7:.1f}" y1="{y_of(m):.1f}" y2="{y_of(m):.1f}" '
                             f'stroke="{color}" stroke-width="3"/>')
                for i, y in enumerate(xs):
                    o.append(f'<circle cx="{cx + 5 + (i % 2) * 3:.1f}" cy="{y_of(y):.1f}" r="2.5" fill="none" '
                             f'stroke="{color}"/>')
            return o
        return draw

    for env in ENVS:
        pass
    # one panel per task with its own y range: draw as two SVG files side by side in one
    panels = []
    ranges = {}
    for env in ENVS:
        allv = [x["final"] for x in R.values() if x["dir"].split(os.sep)[-3] == env]
        lo, hi = (min(allv), max(allv)) if allv else (0, 1)
        span = hi - lo or 1.0
        step = 10 ** math.floor(math.log10(span / 4))
        for mult in (1, 2, 5, 10):
            if span / (step * mult) <= 6:
                step *= mult
                break
        lo, hi = math.floor(lo / step) * step, math.ceil(hi / step) * step
        ranges[env] = (lo, hi, [lo + i * step for i in range(int(round((hi - lo) / step)) + 1)])
    # separate y ranges per panel: render each panel as its own svg group
    parts = []
    for env in ENVS:
        p = os.path.join(a.fig_dir, f".returns_{env}.svg")
        lo, hi, ticks = ranges[env]
        svg_panels(("", ""), [(env, ret_panel(env))], "ES-mean test return at 300k", lo, hi, ticks, p, [])
        parts.append(open(p).read().split("\n"))
        os.remove(p)
    W = 380
    out = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{W * 2}" height="390" viewBox="0 0 {W * 2} 390" '
           'font-family="sans-serif" font-size="12">', f'<rect width="{W * 2}" height="390" fill="white"/>',
           f'<text x="{W}" y="16" text-anchor="middle" font-size="13">Noise-free test return of the ES mean at 300k '
           'against reward noise</text>',
           f'<text x="{W}" y="31" text-anchor="middle" font-size="11">bars: mean ± sd over 5 seeds; circles: '
           'seeds; fixed λ = 10 against RPSA</text>']
    for k, lines in enumerate(parts):
        out.append(f'<g transform="translate({k * W},0)">')
        out.extend(l for l in lines[4:] if l and not l.startswith("</svg"))
        out.append("</g>")
    lx = 10
    for color, label in [("#555", "fixed λ = 10"), ("#1f5fbf", "RPSA (c_λ = 1)"), ("#d07a00", "RPSA c_λ = 0.1"),
                         ("#2a9d3a", "RPSA literal sign")]:
        out.append(f'<line x1="{lx}" x2="{lx + 14}" y1="372" y2="372" stroke="{color}" stroke-width="3"/>')
        out.append(f'<text x="{lx + 18}" y="376">{label}</text>')
        lx += 30 + 6.6 * len(label)
    out.append("</svg>")
    open(os.path.join(a.fig_dir, "returns_vs_noise.svg"), "w").write("\n".join(out) + "\n")

    summary = {"q2": {f"{e}:{lv:g}": {k: v for k, v in q.items() if k != "ds"} for (e, lv), q in q2.items()},
               "trend": trend_rows, "inter": [r[:4] + [r[6]] for r in inter],
               "q3": {":".join(map(str, k)): v for k, v in q3.items()},
               "above": k_above, "below": k_below, "n_null": n_all, "p_binom": p_binom, "missing": missing}
    if a.summary:
        sys.stderr.write(json.dumps(summary, indent=1, default=str) + "\n")
    sys.stderr.write(f"wrote {a.out}, {os.path.join(a.fig_dir, 'lambda_vs_noise.svg')}, "
                     f"{os.path.join(a.fig_dir, 'returns_vs_noise.svg')} ({len(R)} runs)\n")


if __name__ == "__main__":
    main()

//! `rpsa es`: any registered strategy (`--es KIND`, default R1-ES), with or
//! without RPSA's λ control (`--rpsa`), on a test function, for tuning
//! before RL.
//!
//! Progress goes to stderr, one line per printed generation; the run ends
//! with one JSON line on stdout:
//! `{"evaluations": N, "best_f": f, "generations": g, "final_lambda": l, "reason": "..."}`.

use std::ops::ControlFlow;
use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use clap::{Args, ValueEnum};
use rpsa_es::functions::{Noise, NoisyProblem, Problem, TestFunction};
use rpsa_es::registry::{self, EsConfig};
use rpsa_es::{
    Driver, InitialMean, LambdaControl, RpsaConfig, SignConvention, Stopping, Strategy,
    WeightScheme,
};

#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum SignArg {
    /// λ grows when consecutive generations are indistinguishable (default).
    NoiseGrows,
    /// Eq. (19) as printed.
    Literal,
}

#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum WeightsArg {
    /// w_i ∝ ln(μ+1) − ln i (Li & Zhang).
    LiZhang,
    /// w_i ∝ ln((λ+1)/2) − ln i (PyPop7).
    Pypop7,
}

#[derive(Args, Debug)]
pub struct EsArgs {
    /// The strategy: a registered kind (r1es, sepcmaes, lmmaes, cem, rmes, openai-es)
    #[arg(long = "es", default_value = "r1es")]
    pub kind: String,
    /// A setting of the strategy's own section, KEY=VALUE (VALUE as JSON, or
    /// a bare string); repeatable. `--lambda` and `--weights` are R1-ES's
    #[arg(long = "opt", value_name = "KEY=VALUE")]
    pub opts: Vec<String>,
    /// Test function: sphere, ellipsoid, rosenbrock, cigar, discus
    #[arg(long = "fn", default_value = "sphere")]
    pub function: String,
    /// Dimension n
    #[arg(long, default_value_t = 10)]
    pub dim: usize,
    /// Seed of sampling, of the noise and of a uniform x0
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Initial step size σ0
    #[arg(long, default_value_t = 20.0 / 3.0)]
    pub sigma0: f64,
    /// Initial mean: a number for every coordinate, or uniform:LO:HI drawn from the seed
    #[arg(long, default_value = "uniform:-10:10")]
    pub x0: String,
    /// Stop at the first evaluation <= this (noisy values when --noise is set)
    #[arg(long, default_value_t = 1e-8)]
    pub target: f64,
    /// Run without a target
    #[arg(long, conflicts_with = "target")]
    pub no_target: bool,
    /// Noise on f: none, additive:S (f + S·N(0,1)) or multiplicative:S (f·(1 + S·N(0,1)))
    #[arg(long, default_value = "none")]
    pub noise: String,
    /// Turn on RPSA population-size control
    #[arg(long)]
    pub rpsa: bool,
    /// Evaluation budget (the initial mean's evaluation included)
    #[arg(long)]
    pub max_evals: Option<u64>,
    /// Generation budget
    #[arg(long)]
    pub max_generations: Option<u64>,
    /// Stop when σ falls below this
    #[arg(long, default_value_t = 1e-12)]
    pub min_sigma: f64,
    /// Initial population size λ (default 4 + ⌊3 ln n⌋)
    #[arg(long)]
    pub lambda: Option<usize>,
    /// Recombination weights
    #[arg(long, value_enum, default_value = "li-zhang")]
    pub weights: WeightsArg,
    /// RPSA: tolerated rank difference r* (eq. 19)
    #[arg(long)]
    pub r_star: Option<f64>,
    /// RPSA: smoothing rate c_λ (eq. 19)
    #[arg(long)]
    pub c_lambda: Option<f64>,
    /// RPSA: damping d_λ (eq. 20)
    #[arg(long)]
    pub d_lambda: Option<f64>,
    /// RPSA: smallest λ (default: the initial λ)
    #[arg(long)]
    pub lambda_min: Option<usize>,
    /// RPSA: largest λ (default: 10 × the initial λ)
    #[arg(long)]
    pub lambda_max: Option<usize>,
    /// RPSA: sign convention of eq. (19)
    #[arg(long, value_enum, default_value = "noise-grows")]
    pub sign: SignArg,
    /// Print every N-th generation (0: 1-10, then every 10th, every 100th past 1000)
    #[arg(long, default_value_t = 0)]
    pub every: u64,
    /// Print only the final JSON line
    #[arg(long, short)]
    pub quiet: bool,
    /// Write a checkpoint (JSON) here every --checkpoint-every generations
    #[arg(long)]
    pub checkpoint: Option<PathBuf>,
    #[arg(long, default_value_t = 100)]
    pub checkpoint_every: u64,
    /// Resume from this checkpoint (same other arguments)
    #[arg(long)]
    pub resume: Option<PathBuf>,
}

fn should_print(every: u64, g: u64) -> bool {
    match every {
        0 => g <= 10 || (g <= 1000 && g.is_multiple_of(10)) || g.is_multiple_of(100),
        n => g.is_multiple_of(n),
    }
}

pub fn run(args: &EsArgs) -> Result<()> {
    let function: TestFunction = args.function.parse().context("--fn")?;
    let noise: Noise = args.noise.parse().context("--noise")?;
    let x0: InitialMean = args.x0.parse().context("--x0")?;
    if args.dim == 0 {
        bail!("--dim must be at least 1");
    }
    // m0, the mean and a few vectors of n: refused before they are allocated
    // (λ × n is checked when the strategy is built).
    let bytes = rpsa_core::memory::product(&[args.dim, 8, 8]);
    if let Err(e) = rpsa_core::memory::check("--dim", args.dim, bytes) {
        bail!("{e}");
    }
    let m0 = x0.sample(args.dim, args.seed);
    let rpsa = args.rpsa.then(|| {
        let d = RpsaConfig::default();
        RpsaConfig {
            c_lambda: args.c_lambda.unwrap_or(d.c_lambda),
            r_star: args.r_star.unwrap_or(d.r_star),
            d_lambda: args.d_lambda.unwrap_or(d.d_lambda),
            lambda_min: args.lambda_min,
            lambda_max: args.lambda_max,
            sign: match args.sign {
                SignArg::NoiseGrows => SignConvention::NoiseGrows,
                SignArg::Literal => SignConvention::Literal,
            },
        }
    });
    if rpsa.is_none()
        && (args.r_star.is_some() || args.c_lambda.is_some() || args.lambda_max.is_some())
    {
        bail!("--r-star, --c-lambda and --lambda-max need --rpsa");
    }
    let mut options = serde_json::Map::new();
    if let Some(l) = args.lambda {
        options.insert("lambda".into(), l.into());
    }
    if args.kind == "r1es" {
        let w = match args.weights {
            WeightsArg::LiZhang => WeightScheme::LiZhang,
            WeightsArg::Pypop7 => WeightScheme::Pypop7,
        };
        options.insert("weights".into(), serde_json::to_value(w)?);
    }
    for o in &args.opts {
        let (k, v) = o
            .split_once('=')
            .with_context(|| format!("--opt {o:?}: expected KEY=VALUE"))?;
        let v = serde_json::from_str(v.trim())
            .unwrap_or_else(|_| serde_json::Value::String(v.trim().to_string()));
        options.insert(k.trim().to_string(), v);
    }
    let es = registry::build(&EsConfig {
        kind: args.kind.clone(),
        options: serde_json::Value::Object(options),
        lambda: rpsa.map_or(LambdaControl::Fixed, LambdaControl::Rpsa),
        seed: args.seed,
        m0,
        sigma0: args.sigma0,
        maximize: false,
    })?;
    let stopping = Stopping {
        target: (!args.no_target).then_some(args.target),
        max_evaluations: args.max_evals,
        max_generations: args.max_generations,
        min_sigma: Some(args.min_sigma),
    };
    let mut driver = Driver::new(es, stopping);
    if let Some(path) = &args.checkpoint {
        driver = driver.checkpoint_every(path, args.checkpoint_every);
    }
    if let Some(path) = &args.resume {
        driver
            .load(path)
            .with_context(|| format!("resuming from {}", path.display()))?;
    }
    let mut problem = NoisyProblem::new(Problem::new(function, args.dim), noise, args.seed);
    let clean = Problem::new(function, args.dim);
    let noisy = noise != Noise::None;
    if !args.quiet {
        eprintln!(
            "# rpsa es: {} on {function} n={} seed={} σ0={} x0={x0} noise={noise} rpsa={} λ0={}",
            args.kind,
            args.dim,
            args.seed,
            args.sigma0,
            args.rpsa,
            driver.strategy.lambda()
        );
        eprintln!(
            "{:>7} {:>10} {:>12} {:>12} {:>11} {:>6}",
            "gen", "evals", "best_so_far", "gen_best", "sigma", "lambda"
        );
    }
    let (every, quiet) = (args.every, args.quiet);
    let summary = driver.run(
        |x| problem.eval(x),
        |m| {
            let g = m.get("es/generation").unwrap_or(0.0) as u64 + 1;
            if !quiet && should_print(every, g) {
                eprintln!(
                    "{:>7} {:>10} {:>12.4e} {:>12.4e} {:>11.3e} {:>6}",
                    g,
                    m.get("es/evaluations").unwrap_or(0.0),
                    m.get("es/best_so_far_f").unwrap_or(f64::NAN),
                    m.get("es/best_f").unwrap_or(f64::NAN),
                    m.get("es/sigma").unwrap_or(f64::NAN),
                    m.get("es/lambda_next")
                        .or(m.get("es/lambda"))
                        .unwrap_or(0.0),
                );
            }
            ControlFlow::Continue(())
        },
    )?;
    if noisy && !quiet {
        eprintln!(
            "# true f at the final mean: {:.6e}",
            clean.eval(driver.strategy.mean())
        );
    }
    let line = serde_json::json!({
        "evaluations": summary.evaluations,
        "best_f": summary.best_f,
        "generations": summary.generations,
        "final_lambda": summary.final_lambda,
        "reason": summary.reason.as_str(),
    });
    println!("{line}");
    Ok(())
}

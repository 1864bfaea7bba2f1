//! Where a pure-ES rollout step goes: the trainer's rollout pool playing
//! R1-ES candidates, against the same pool stepping the same environments
//! without the policy.
//!
//! `cargo run --release -p rpsa-erl --example rollout_gap -- [ENV] [THREADS] [GENERATIONS] [HIDDEN]`
//! (defaults `HalfCheetah-v5`, `2`, `5`, `256,256`). R1-ES as the `r1es`
//! preset builds it (λ = 10, σ0 = 0.05, m0 PyTorch's initialisation of the
//! actor's deterministic part); each generation's candidates are played by
//! `rpsa_erl::rollout::run_parallel` on THREADS environments, then on the
//! same environments, one job per episode, in turn:
//! - `pipeline`: the candidates' episodes (`act`, then `step`), recorded;
//! - `replay`: each episode's recorded actions from its `reset(seed)`, no
//!   policy: the very same trajectories;
//! - `replay+forward`: the replay with each candidate's forward pass on each
//!   observation as well (its result unused);
//! - `random`: uniform random actions from the same resets, as many steps
//!   (restarting where an episode ends): the trajectories `rpsa bench env`
//!   times.
//!
//! Prints each one's env steps/s over all generations and its ratio to the
//! pipeline's. The ES is told the returns, so the candidates move as in a run.

use std::hint::black_box;
use std::time::Instant;

use rand::Rng as _;
use rpsa_agents::{ActorLayout, FlatPolicy, Scratch};
use rpsa_envs::rollout::OrderedJobs;
use rpsa_envs::{Env, Kwargs, make};
use rpsa_erl::rollout::{Job, run_parallel};
use rpsa_es::LambdaControl;
use rpsa_es::registry::{self, EsConfig};

/// Runs `step(env, i)` for i in 0..n on the environments, one worker each.
fn pool(envs: &mut [Box<dyn Env>], n: usize, step: impl Fn(&mut dyn Env, usize) + Sync) -> f64 {
    let queue = OrderedJobs::<()>::new(n);
    let t0 = Instant::now();
    queue.run_all(envs, |env, i| step(env.as_mut(), i), |_| false);
    t0.elapsed().as_secs_f64()
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let arg = |i: usize, d: &'static str| args.get(i).map_or(d, String::as_str).to_string();
    let id = arg(0, "HalfCheetah-v5");
    let threads: usize = arg(1, "2").parse().expect("a thread count");
    let generations: u64 = arg(2, "5").parse().expect("a number");
    let hidden: Vec<usize> = arg(3, "256,256")
        .split(',')
        .map(|s| s.parse().expect("a width"))
        .collect();
    let mk = || make(&id, &Kwargs::default(), None).expect("a registered env");
    let mut envs: Vec<Box<dyn Env>> = (0..threads).map(|_| mk()).collect();
    let space = envs[0].action_space().clone();
    let obs_dim = envs[0].observation_space().dim();
    let act_dim = space.dim();
    let layout = ActorLayout::new(obs_dim, hidden, space.low.clone(), space.high.clone())
        .expect("a valid layout");

    // m0: nn.Linear's initialisation of the deterministic part.
    let mut rng = rpsa_core::derive_rng(0, &[7]);
    let mut m0 = Vec::with_capacity(layout.deterministic_dim());
    let mut fan_in = 1;
    for b in layout.blocks() {
        if b.name.ends_with("weight") {
            fan_in = b.shape[0];
        }
        let bound = 1.0 / (fan_in as f64).sqrt();
        m0.extend((0..b.len()).map(|_| rng.random_range(-bound..bound)));
    }
    m0.truncate(layout.deterministic_dim());
    let mut es = registry::build(&EsConfig {
        kind: "r1es".into(),
        options: serde_json::json!({ "lambda": 10 }),
        lambda: LambdaControl::Fixed,
        seed: 0,
        m0,
        sigma0: 0.05,
        maximize: true,
    })
    .expect("R1-ES");
    es.set_threads(Some(threads));

    let mut t = [0.0f64; 4];
    let mut steps = 0usize;
    for g in 0..generations {
        let policies: Vec<FlatPolicy> = es
            .ask()
            .iter()
            .map(|x| FlatPolicy::from_f64(layout.clone(), x).expect("finite"))
            .collect();
        let jobs: Vec<Job<'_>> = policies
            .iter()
            .enumerate()
            .map(|(k, p)| Job {
                policy: p,
                seed: g * 1000 + k as u64,
                candidate: Some(k),
            })
            .collect();
        let t0 = Instant::now();
        let episodes = run_parallel(&mut envs, &jobs, true).expect("episodes");
        t[0] += t0.elapsed().as_secs_f64();
        let returns: Vec<f64> = episodes.iter().map(|e| e.ret).collect();
        let actions: Vec<&[f64]> = episodes
            .iter()
            .map(|e| &e.transitions.as_ref().expect("recorded").actions[..])
            .collect();
        steps += episodes.iter().map(|e| e.len).sum::<usize>();

        for (k, forward) in [(1, false), (2, true)] {
            t[k] += pool(&mut envs, jobs.len(), |env, i| {
                let mut scratch = Scratch::new(&layout);
                env.reset(jobs[i].seed);
                let mut out = vec![0.0; act_dim];
                for a in actions[i].chunks_exact(act_dim) {
                    let s = env.step(a).expect("a valid action");
                    if forward {
                        policies[i]
                            .act_with(&s.obs, &mut out, &mut scratch)
                            .expect("sizes");
                        black_box(&out);
                    }
                    black_box(&s.obs);
                }
            });
        }
        let random: Vec<Vec<f64>> = (0..jobs.len())
            .map(|i| {
                (0..actions[i].len())
                    .map(|j| {
                        let d = j % act_dim;
                        space.low[d] + (space.high[d] - space.low[d]) * rng.random::<f64>()
                    })
                    .collect()
            })
            .collect();
        t[3] += pool(&mut envs, jobs.len(), |env, i| {
            env.reset(jobs[i].seed);
            for a in random[i].chunks_exact(act_dim) {
                let s = env.step(a).expect("a valid action");
                if s.terminated || s.truncated {
                    env.reset(jobs[i].seed);
                }
                black_box(&s.obs);
            }
        });
        es.tell(&returns).expect("finite returns");
    }
    println!(
        "{id}: {threads} threads, {generations} generations of 10, {steps} steps, actor {} parameters",
        layout.deterministic_dim()
    );
    for (name, v) in ["pipeline", "replay", "replay+forward", "random"]
        .iter()
        .zip(t)
    {
        println!(
            "{name:>16}: {:8.0} steps/s, {:6.2} µs/step/thread, pipeline / this {:.3}",
            steps as f64 / v,
            v / steps as f64 * threads as f64 * 1e6,
            t[0].recip() / v.recip()
        );
    }
}

//! The episode loop's cost over the bare environment: `run_episode` (without
//! and with recording the transitions) and `run_episode_breakdown` against a
//! hand-written `reset`/`step` loop on the same task, seed and policy, in the
//! same run. `cargo bench -p rpsa-envs --bench rollout`; the ratios to
//! `raw_loop` are what to compare across machines.

use std::hint::black_box;
use std::time::Duration;

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use rpsa_envs::rollout::{run_episode, run_episode_breakdown};
use rpsa_envs::{Env, Kwargs, make};

/// A fixed linear policy squashed by tanh: cheap next to a MuJoCo step.
fn policy(obs: &[f64], act: &mut [f64]) {
    for (i, a) in act.iter_mut().enumerate() {
        let z: f64 = obs
            .iter()
            .enumerate()
            .map(|(j, o)| o * (0.01 * ((i * 7 + j) % 13) as f64 - 0.06))
            .sum();
        *a = z.tanh();
    }
}

/// The loop every rollout function wraps, written out: reset, then step until
/// the episode ends or `limit` steps.
fn raw_loop(env: &mut dyn Env, seed: u64, limit: usize) -> f64 {
    let mut obs = env.reset(seed);
    let mut action = vec![0.0; env.action_space().dim()];
    let mut ret = 0.0;
    for _ in 0..limit {
        policy(&obs, &mut action);
        let s = env.step(&action).expect("step");
        ret += s.reward;
        if s.terminated || s.truncated {
            break;
        }
        obs = s.obs;
    }
    ret
}

fn episodes(c: &mut Criterion) {
    // 200-step episodes (time limit): HalfCheetah never terminates early.
    const LEN: usize = 200;
    for id in ["HalfCheetah-v5", "Hopper-v5"] {
        let mut group = c.benchmark_group(format!("episode_{id}_{LEN}_steps"));
        group
            .sample_size(20)
            .warm_up_time(Duration::from_secs(1))
            .measurement_time(Duration::from_secs(3));
        let mut env = make(id, &Kwargs::default(), Some(LEN)).expect("task");
        let p = &mut policy as &mut dyn FnMut(&[f64], &mut [f64]);
        group.bench_function(BenchmarkId::from_parameter("raw_loop"), |b| {
            b.iter(|| black_box(raw_loop(env.as_mut(), black_box(3), LEN)))
        });
        for record in [false, true] {
            let name = if record {
                "run_episode_record"
            } else {
                "run_episode"
            };
            group.bench_function(BenchmarkId::from_parameter(name), |b| {
                b.iter(|| {
                    let ep = run_episode(env.as_mut(), black_box(3), None, record, p).unwrap();
                    black_box(ep.ret)
                })
            });
        }
        group.bench_function(BenchmarkId::from_parameter("run_episode_breakdown"), |b| {
            b.iter(|| {
                black_box(
                    run_episode_breakdown(env.as_mut(), black_box(3), p)
                        .unwrap()
                        .ret,
                )
            })
        });
        group.finish();
    }
}

criterion_group!(benches, episodes);
criterion_main!(benches);

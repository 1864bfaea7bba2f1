//! The phases of one generation, each named after the lines of Algorithm 1
//! it implements (see the module docs of [`super`]).

use std::time::Instant;

use rand::Rng as _;
use rpsa_agents::{FlatPolicy, ReplayBuffer};
use rpsa_core::Metrics;
use rpsa_core::rng::streams;
use rpsa_envs::rollout::Episode;
use rpsa_es::{Injection, Strategy};

use super::{Trainer, episode_seed, mean_std};
use crate::ErlError;
use crate::config::InjectionMode;
use crate::rollout::{Job, push_transitions, run_parallel};

/// Reset-seed slot of the SAC actor's stochastic episode in a generation.
const SAC_EPISODE_SLOT: u64 = u64::MAX;
/// Reset-seed slot of the injected SAC actor's deterministic episode.
const INJECT_SLOT: u64 = u64::MAX - 1;

/// What one generation has done so far: its metrics, counts and timings.
#[derive(Debug, Default)]
pub(super) struct Generation {
    pub t: u64,
    /// Whether line 29 (the exchange between ES and SAC) runs in this generation.
    pub sync: bool,
    pub metrics: Metrics,
    /// Environment steps of the ES episodes (candidates and injected actor).
    pub es_steps: u64,
    pub loss_sums: Metrics,
    pub updates: u64,
    pub rollout_s: f64,
    pub es_s: f64,
    pub sac_episode_s: f64,
    pub gradient_s: f64,
}

impl Generation {
    pub fn new(t: u64, omega: u64) -> Self {
        Self {
            t,
            sync: t.is_multiple_of(omega),
            ..Self::default()
        }
    }

    fn add_update(&mut self, m: &Metrics) {
        for (k, v) in &m.entries {
            let prev = self.loss_sums.get(k).unwrap_or(0.0);
            self.loss_sums.set(k.clone(), prev + v);
        }
        self.updates += 1;
    }
}

/// The episodes of one ES generation.
pub(super) struct Rollouts {
    /// λ candidates' episodes, then the injected SAC actor's if any.
    pub episodes: Vec<Episode>,
    pub lambda: usize,
    /// The candidates' parameters (kept for `es-to-rl`).
    pub candidates: Vec<Vec<f64>>,
    /// The injected SAC actor's deterministic parameters (`rl-to-es`).
    pub injected: Option<Vec<f64>>,
}

impl Rollouts {
    /// The candidates' returns, in ask order.
    pub fn returns(&self) -> Vec<f64> {
        self.episodes[..self.lambda].iter().map(|e| e.ret).collect()
    }
}

impl Trainer {
    fn injection(&self, g: &Generation, mode: InjectionMode) -> bool {
        g.sync && self.cfg.hybrid.injection == mode && self.sac.is_some()
    }

    /// Lines 5-11 (and the injected actor's episode of line 29, `rl-to-es`):
    /// λ_t candidates sampled by R1-ES play one deterministic episode each, in
    /// parallel; their transitions go into the replay buffer in job order.
    pub(super) fn ask_and_rollouts(&mut self, g: &mut Generation) -> Result<Rollouts, ErlError> {
        let t0 = Instant::now();
        let es_to_rl = self.injection(g, InjectionMode::EsToRl);
        let rl_to_es = self.injection(g, InjectionMode::RlToEs);
        let es = self.es.as_mut().expect("an ES algorithm");
        let pop = es.ask();
        let lambda = pop.len();
        let mut policies = Vec::with_capacity(lambda + 1);
        for x in pop.iter() {
            policies.push(FlatPolicy::from_f64(self.layout.clone(), x)?);
        }
        let candidates: Vec<Vec<f64>> = if es_to_rl {
            pop.iter().map(|x| x.to_vec()).collect()
        } else {
            Vec::new()
        };
        let injected = if rl_to_es {
            let flat = self.sac.as_ref().expect("sac present").actor_flat_f64();
            let det = flat[..self.det_dim].to_vec();
            policies.push(FlatPolicy::from_f64(self.layout.clone(), &det)?);
            Some(det)
        } else {
            None
        };
        let seed = self.cfg.seed;
        let jobs: Vec<Job> = policies
            .iter()
            .enumerate()
            .map(|(i, p)| {
                let slot = if i < lambda { i as u64 } else { INJECT_SLOT };
                Job {
                    policy: p,
                    seed: episode_seed(seed, &[streams::ENV_RESET, g.t, slot]),
                }
            })
            .collect();
        let episodes = run_parallel(&mut self.envs, &jobs, self.buffer.is_some())?;
        g.rollout_s += t0.elapsed().as_secs_f64();
        if let Some(buffer) = self.buffer.as_mut() {
            for tr in episodes.iter().filter_map(|e| e.transitions.as_ref()) {
                push_transitions(tr, buffer)?;
            }
        }
        g.es_steps = episodes.iter().map(|e| e.len as u64).sum();
        self.c.episodes += episodes.len() as u64;
        self.c.total_steps += g.es_steps;
        Ok(Rollouts {
            episodes,
            lambda,
            candidates,
            injected,
        })
    }

    /// Lines 12-21 (and line 29, `rl-to-es`): the R1-ES update of m, p and σ
    /// (eqs. 11-15) and RPSA's λ (eqs. 16-20) from the candidates' returns;
    /// the injected SAC actor takes the place of the worst candidate.
    pub(super) fn tell(&mut self, g: &mut Generation, r: &Rollouts) -> Result<(), ErlError> {
        let es = self.es.as_mut().expect("an ES algorithm");
        let returns = r.returns();
        // The ES minimises: fitness = −return.
        let fitness: Vec<f64> = returns.iter().map(|r| -r).collect();
        let t1 = Instant::now();
        let es_metrics = match &r.injected {
            Some(x) => {
                let ret = r.episodes[r.lambda].ret;
                let inj = Injection { x, fitness: -ret };
                g.metrics.set("charts/injected_return", ret);
                es.tell_with_injection(&fitness, &[inj])?
            }
            None => es.tell(&fitness)?,
        };
        g.es_s += t1.elapsed().as_secs_f64();
        let (mean_ret, _) = mean_std(&returns);
        let best = returns.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
        g.metrics
            .set("charts/best_return", best)
            .set("charts/mean_return", mean_ret);
        g.metrics
            .set("es/lambda", r.lambda as f64)
            .set("es/sigma", es.sigma());
        g.metrics.extend(&es_metrics);
        g.metrics.set("es/next_lambda", es.lambda() as f64);
        Ok(())
    }

    /// Line 29, `es-to-rl`: the best candidate of the generation becomes the
    /// SAC actor's deterministic part (its log-std head is kept, its Adam
    /// moments reset).
    pub(super) fn inject_es_to_rl(&mut self, g: &Generation, r: &Rollouts) -> Result<(), ErlError> {
        if !self.injection(g, InjectionMode::EsToRl) {
            return Ok(());
        }
        let sac = self.sac.as_mut().expect("sac present");
        let bi = r
            .returns()
            .iter()
            .enumerate()
            .max_by(|a, b| a.1.total_cmp(b.1))
            .map(|(i, _)| i)
            .unwrap_or(0);
        let mut flat = sac.actor_flat_f64();
        flat[..self.det_dim].copy_from_slice(&r.candidates[bi]);
        sac.set_actor_flat_f64(&flat)?;
        sac.reset_actor_optimizer();
        Ok(())
    }

    /// Lines 22-23: the SAC actor's stochastic episode into the buffer, with
    /// SAC's own gradient steps interleaved.
    pub(super) fn sac_episode(&mut self, g: &mut Generation) -> Result<(), ErlError> {
        let t0 = Instant::now();
        let (Some(sac), Some(buffer)) = (self.sac.as_mut(), self.buffer.as_mut()) else {
            return Ok(());
        };
        let env = self.envs[0].as_mut();
        let cfg = &self.cfg.sac;
        let mut obs = env.reset(episode_seed(
            self.cfg.seed,
            &[streams::ENV_RESET, g.t, SAC_EPISODE_SLOT],
        ));
        let (mut ret, mut len) = (0.0, 0u64);
        let space = env.action_space().clone();
        let mut grad_time = 0.0;
        loop {
            let action: Vec<f64> = if self.c.total_steps < cfg.learning_starts as u64 {
                (0..space.dim())
                    .map(|j| self.rng.random_range(space.low[j]..=space.high[j]))
                    .collect()
            } else {
                sac.act(&obs, &mut self.rng)?
            };
            let step = env.step(&action)?;
            if !step.reward.is_finite() {
                return Err(ErlError::Data(format!(
                    "{}: non-finite reward {}",
                    env.id(),
                    step.reward
                )));
            }
            buffer.push(&obs, &action, step.reward, &step.obs, step.terminated)?;
            ret += step.reward;
            len += 1;
            self.c.total_steps += 1;
            if self
                .c
                .total_steps
                .is_multiple_of(cfg.train_freq.max(1) as u64)
                && ready(buffer, cfg)
            {
                let g0 = Instant::now();
                for _ in 0..cfg.gradient_steps {
                    let um = sac.update(buffer, &mut self.rng)?;
                    g.add_update(&um);
                }
                grad_time += g0.elapsed().as_secs_f64();
            }
            if step.terminated || step.truncated {
                break;
            }
            obs = step.obs;
        }
        self.c.episodes += 1;
        g.metrics
            .set("charts/sac_return", ret)
            .set("charts/sac_length", len as f64);
        g.sac_episode_s += t0.elapsed().as_secs_f64() - grad_time;
        g.gradient_s += grad_time;
        Ok(())
    }

    /// Lines 24-27: the gradient steps owed to the ES episodes' environment
    /// steps (`hybrid.updates_per_env_step` each, fractions carried over).
    pub(super) fn owed_updates(&mut self, g: &mut Generation) -> Result<(), ErlError> {
        let (Some(sac), Some(buffer)) = (self.sac.as_mut(), self.buffer.as_mut()) else {
            return Ok(());
        };
        let g0 = Instant::now();
        self.c.update_debt += self.cfg.hybrid.updates_per_env_step * g.es_steps as f64;
        if ready(buffer, &self.cfg.sac) {
            while self.c.update_debt >= 1.0 {
                let um = sac.update(buffer, &mut self.rng)?;
                g.add_update(&um);
                self.c.update_debt -= 1.0;
            }
        } else {
            self.c.update_debt = 0.0;
        }
        g.gradient_s += g0.elapsed().as_secs_f64();
        g.metrics.set("charts/alpha", sac.alpha());
        Ok(())
    }

    /// Writes the generation's metrics and timing records; returns the metrics record.
    pub(super) fn log_generation(&mut self, g: Generation) -> Result<Metrics, ErlError> {
        self.c.updates += g.updates;
        let mut m = g.metrics;
        if g.updates > 0 {
            for (k, v) in &g.loss_sums.entries {
                if k.starts_with("losses/") {
                    m.set(k.clone(), v / g.updates as f64);
                }
            }
        }
        self.c.generation += 1;
        let mut rec = Metrics::new();
        rec.set("step", self.c.total_steps as f64)
            .set("generation", g.t as f64)
            .set("episodes", self.c.episodes as f64)
            .set("updates", self.c.updates as f64);
        rec.extend(&m);
        self.logs.write_metrics(&rec)?;
        let wall = self.c.wall_before + self.started.elapsed().as_secs_f64();
        let mut tm = Metrics::new();
        tm.set("step", self.c.total_steps as f64)
            .set("time/wall_s", wall)
            .set("time/rollout_s", g.rollout_s)
            .set("time/es_update_s", g.es_s)
            .set("time/sac_episode_s", g.sac_episode_s)
            .set("time/gradient_s", g.gradient_s);
        self.logs.write_timing(&tm)?;
        Ok(rec)
    }

    /// Evaluation on the step grid, after the generation that reaches a grid point.
    pub(super) fn scheduled_evaluation(&mut self) -> Result<Option<Metrics>, ErlError> {
        let every = self.cfg.eval.every_steps;
        if self.c.total_steps >= self.c.next_eval * every {
            let grid = (self.c.total_steps / every) * every;
            return Ok(Some(self.evaluate(grid)?));
        }
        Ok(None)
    }

    /// Deterministic evaluation episodes of the policies the algorithm deploys.
    pub(super) fn evaluate(&mut self, grid_step: u64) -> Result<Metrics, ErlError> {
        let k = self.c.next_eval;
        let n = self.cfg.eval.episodes;
        let seeds: Vec<u64> = (0..n as u64)
            .map(|e| episode_seed(self.cfg.seed, &[streams::EVAL, k, e]))
            .collect();
        let mut candidates: Vec<(&str, FlatPolicy)> = Vec::new();
        if let Some(es) = &self.es {
            candidates.push((
                "es_mean",
                FlatPolicy::from_f64(self.layout.clone(), es.mean())?,
            ));
        }
        if let Some(sac) = &self.sac {
            candidates.push(("sac", sac.flat_policy()?));
        }
        let mut rec = Metrics::new();
        rec.set("step", self.c.total_steps as f64)
            .set("grid_step", grid_step as f64);
        let mut best: Option<(&str, f64, f64)> = None;
        for (name, policy) in &candidates {
            let jobs: Vec<Job> = seeds.iter().map(|&s| Job { policy, seed: s }).collect();
            let eps = run_parallel(&mut self.envs, &jobs, false)?;
            let rets: Vec<f64> = eps.iter().map(|e| e.ret).collect();
            let (mean, std) = mean_std(&rets);
            rec.set(format!("eval/{name}"), mean)
                .set(format!("eval/{name}_std"), std);
            if best.is_none_or(|b| mean > b.1) {
                best = Some((name, mean, std));
            }
        }
        let (name, mean, std) = best.expect("every algorithm deploys a policy");
        rec.set("eval/return", mean).set("eval/return_std", std);
        self.c.deployed = name.to_string();
        self.c.last_eval_step = Some(self.c.total_steps);
        self.logs.write_eval(&rec)?;
        self.c.next_eval = self.c.total_steps / self.cfg.eval.every_steps + 1;
        Ok(rec)
    }
}

fn ready(buffer: &ReplayBuffer, cfg: &rpsa_agents::SacConfig) -> bool {
    buffer.len() >= cfg.learning_starts.max(cfg.batch_size)
}

//! The phases of one generation, each named after the lines of Algorithm 1
//! it implements (see the module docs of [`super`]).

use std::time::Instant;

use rand::Rng as _;
use rand_distr::StandardNormal;
use rpsa_agents::FlatPolicy;
use rpsa_core::Metrics;
use rpsa_core::rng::streams;
use rpsa_envs::rollout::{Episode, check_finite};
use rpsa_es::{EsError, Injection, Strategy};

use super::{EVAL_FILE, EpisodeRecord, METRICS_FILE, Trainer, episode_seed, mean_std, no_learner};
use crate::ErlError;
use crate::config::{Budget, InjectionMode};
use crate::rollout::{Job, push_transitions};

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
    /// Environment steps before the generation.
    pub start_step: u64,
    /// The ES mean m_t the generation sampled around: what an evaluation
    /// inside the generation deploys (its `tell` has not happened yet as far
    /// as the step count is concerned).
    pub mean_before: Option<Vec<f64>>,
    pub metrics: Metrics,
    /// Environment steps of the ES episodes (candidates and injected actor).
    pub es_steps: u64,
    pub loss_sums: Metrics,
    pub updates: u64,
    /// Evaluation records made during the generation.
    pub evals: Vec<Metrics>,
    /// Episodes cut short by [`Budget::Exact`] (those left no step included).
    pub cut: usize,
    /// The generation's training episodes, in the order their steps count.
    pub episodes: Vec<EpisodeRecord>,
    pub rollout_s: f64,
    /// Of `rollout_s`: sampling the population and building its policies.
    pub ask_s: f64,
    pub es_s: f64,
    pub sac_episode_s: f64,
    pub gradient_s: f64,
    pub eval_s: f64,
}

impl Generation {
    pub fn new(t: u64, omega: u64, start_step: u64) -> Self {
        Self {
            t,
            sync: t.is_multiple_of(omega),
            start_step,
            ..Self::default()
        }
    }

    fn add_update(&mut self, m: &Metrics) {
        self.add_updates(m, 1);
    }

    /// `n` gradient steps whose mean metrics are `m`.
    fn add_updates(&mut self, m: &Metrics, n: u64) {
        for (k, v) in &m.entries {
            let prev = self.loss_sums.get(k).unwrap_or(0.0);
            self.loss_sums.set(k.clone(), prev + v * n as f64);
        }
        self.updates += n;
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
    /// How many of `episodes`, from the first, were played whole: all of
    /// them, but in a generation [`Budget::Exact`] cut.
    pub complete: usize,
}

impl Rollouts {
    /// The candidates' returns, in ask order.
    pub fn returns(&self) -> Vec<f64> {
        self.episodes[..self.lambda].iter().map(|e| e.ret).collect()
    }

    /// Whether [`Budget::Exact`] cut an episode of the generation.
    pub fn cut(&self) -> bool {
        self.complete < self.episodes.len()
    }
}

/// Which ES mean an evaluation deploys.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum EsMean {
    /// m_t, sampled around by the generation in progress.
    Before,
    /// The strategy's current mean (the generation is complete).
    Current,
}

impl Trainer {
    fn injection(&self, g: &Generation, mode: InjectionMode) -> bool {
        g.sync && self.cfg.hybrid.injection == mode && self.rl.is_some()
    }

    /// The steps the budget has left after step `from` under
    /// [`Budget::Exact`]; `None` under [`Budget::Generation`], which never
    /// cuts.
    pub(super) fn budget_left(&self, from: u64) -> Option<u64> {
        match self.cfg.budget {
            Budget::Exact => Some(self.cfg.steps.saturating_sub(from)),
            Budget::Generation => None,
        }
    }

    /// Whether `jobs` episodes played from step `from` may pass the budget
    /// left, so that they must be recorded to be cut (an episode ends at the
    /// environment's time limit; one without a limit always may).
    fn may_cut(&self, from: u64, jobs: usize) -> bool {
        let limit = self.envs.first().and_then(|e| e.max_episode_steps());
        self.budget_left(from).is_some_and(|left| match limit {
            Some(t) => (jobs as u64).saturating_mul(t as u64) > left,
            None => true,
        })
    }

    /// Lines 5-11 (and the injected actor's episode of line 29, `rl-to-es`):
    /// λ_t candidates sampled by R1-ES play one deterministic episode each, in
    /// parallel; their transitions go into the replay buffer in job order,
    /// which is the order their environment steps are counted in.
    pub(super) fn ask_and_rollouts(&mut self, g: &mut Generation) -> Result<Rollouts, ErlError> {
        let t0 = Instant::now();
        let es_to_rl = self.injection(g, InjectionMode::EsToRl);
        let rl_to_es = self.injection(g, InjectionMode::RlToEs);
        let es = self.es.as_mut().expect("an ES algorithm");
        g.mean_before = Some(es.mean().to_vec());
        let generation = es.generation();
        let ta = Instant::now();
        let pop = es.ask();
        let lambda = pop.len();
        let mut policies = Vec::with_capacity(lambda + 1);
        for (i, x) in pop.iter().enumerate() {
            policies.push(candidate_policy(&self.layout, x, generation, i)?);
        }
        g.ask_s += ta.elapsed().as_secs_f64();
        let candidates: Vec<Vec<f64>> = if es_to_rl {
            pop.iter().map(|x| x.to_vec()).collect()
        } else {
            Vec::new()
        };
        let injected = match (&self.rl, rl_to_es) {
            (Some(rl), true) => {
                let flat = rl.learner.actor_flat_f64();
                let det = flat[..self.det_dim].to_vec();
                policies.push(FlatPolicy::from_f64(self.layout.clone(), &det)?);
                Some(det)
            }
            _ => None,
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
                    candidate: (i < lambda).then_some(i),
                }
            })
            .collect();
        let record = self.rl.is_some() || self.may_cut(g.start_step, jobs.len());
        let mut episodes = self.play(&jobs, record, Some(generation))?;
        g.rollout_s += t0.elapsed().as_secs_f64();
        let complete = match self.budget_left(g.start_step) {
            Some(left) => cut_to_budget(&mut episodes, left)?,
            None => episodes.len(),
        };
        g.cut = episodes.len() - complete;
        self.take_es_episodes(g, &mut episodes, lambda)?;
        Ok(Rollouts {
            episodes,
            lambda,
            candidates,
            injected,
            complete,
        })
    }

    /// What a generation does with its ES episodes once played (λ
    /// candidates, then the injected actor's): the test hook's tampering,
    /// the reward noise of each episode's slot, their transitions into the
    /// buffer (in job order), the step and episode counts.
    fn take_es_episodes(
        &mut self,
        g: &mut Generation,
        episodes: &mut [Episode],
        lambda: usize,
    ) -> Result<(), ErlError> {
        if let Some(after) = self.tamper_after {
            tamper(episodes, g.start_step, after);
        }
        if self.cfg.reward_noise_std > 0.0 {
            for (i, ep) in episodes.iter_mut().enumerate() {
                let slot = if i < lambda { i as u64 } else { INJECT_SLOT };
                let mut rng = reward_noise_rng(self.cfg.seed, g.t, slot);
                add_reward_noise(ep, self.cfg.reward_noise_std, &mut rng);
            }
        }
        if let Some(rl) = self.rl.as_mut() {
            for tr in episodes.iter().filter_map(|e| e.transitions.as_ref()) {
                push_transitions(tr, &mut rl.buffer)?;
            }
        }
        g.es_steps = episodes.iter().map(|e| e.len as u64).sum();
        // An episode the budget left no step is not one.
        let played = |ep: &Episode| g.cut == 0 || ep.len > 0;
        self.c.episodes += episodes.iter().filter(|e| played(e)).count() as u64;
        let mut step = g.start_step;
        for (i, ep) in episodes.iter().enumerate() {
            if !played(ep) {
                continue;
            }
            step += ep.len as u64;
            let es = i < lambda;
            g.episodes.push(EpisodeRecord {
                source: if es { "es" } else { "injected" },
                index: es.then_some(i),
                ret: ep.ret,
                len: ep.len as u64,
                step,
            });
        }
        Ok(())
    }

    /// Lines 12-21 (and line 29, `rl-to-es`): the R1-ES update of m, p and σ
    /// (eqs. 11-15) and RPSA's λ (eqs. 16-20) from the candidates' returns
    /// (maximised through [`rpsa_es::Maximize`]); the injected SAC actor takes
    /// the place of the worst candidate.
    ///
    /// A generation [`Budget::Exact`] cut is not told: the ES stays as it
    /// was, and its records say so (`charts/cut_episodes`; the returns
    /// reported are the whole candidates').
    pub(super) fn tell(&mut self, g: &mut Generation, r: &Rollouts) -> Result<(), ErlError> {
        if r.cut() {
            return self.not_told(g, r);
        }
        let es = self.es.as_mut().expect("an ES algorithm");
        let returns = r.returns();
        let t1 = Instant::now();
        let kind = &self.cfg.es.kind;
        let named = |e: EsError| match e {
            e @ EsError::NonFiniteState { .. } => ErlError::Data(format!("ES {kind}: {e}")),
            e => e.into(),
        };
        let es_metrics = match &r.injected {
            Some(x) => {
                let ret = r.episodes[r.lambda].ret;
                let inj = Injection { x, fitness: ret };
                g.metrics.set("charts/injected_return", ret);
                es.tell_with_injection(&returns, &[inj]).map_err(named)?
            }
            None => es.tell(&returns).map_err(named)?,
        };
        g.es_s += t1.elapsed().as_secs_f64();
        // The tell travels (copies of the returns and the injected actor)
        // only to workers that keep ES replicas.
        if self.workers.keeps_es_replicas() {
            self.workers.es_told(crate::dist::EsTell {
                returns: returns.clone(),
                injection: r.injected.clone().map(|x| (x, r.episodes[r.lambda].ret)),
            })?;
        }
        return_charts(&mut g.metrics, &returns);
        g.metrics
            .set("es/lambda", r.lambda as f64)
            .set("es/sigma", es.sigma());
        g.metrics.extend(&es_metrics);
        g.metrics.set("es/next_lambda", es.lambda() as f64);
        Ok(())
    }

    /// The records of a generation [`Budget::Exact`] cut, which the ES is not
    /// told: the returns of its whole candidates, λ as asked, σ as it stays.
    fn not_told(&mut self, g: &mut Generation, r: &Rollouts) -> Result<(), ErlError> {
        let es = self.es.as_ref().ok_or_else(|| {
            ErlError::Data(format!("algo {} has no ES to tell", self.cfg.algo.name()))
        })?;
        let whole = &r.returns()[..r.complete.min(r.lambda)];
        if !whole.is_empty() {
            return_charts(&mut g.metrics, whole);
        }
        g.metrics
            .set("es/lambda", r.lambda as f64)
            .set("es/sigma", es.sigma())
            .set("es/next_lambda", es.lambda() as f64)
            .set("charts/cut_episodes", g.cut as f64);
        Ok(())
    }

    /// Lines 24-27 for the ES episodes' environment steps, taken in the order
    /// the steps are counted: after step j (j > `learner.learning_starts`),
    /// `hybrid.updates_per_env_step` gradient steps are owed (fractions
    /// carried over), and they sample only the transitions of steps up to j.
    /// Evaluations that fall on the step grid are made in between, so an
    /// evaluation labelled s has exactly the gradient steps owed for the
    /// first s steps. Without SAC (`r1es`) only the evaluations remain.
    pub(super) fn es_steps_updates_and_evaluations(
        &mut self,
        g: &mut Generation,
    ) -> Result<(), ErlError> {
        let upe = self.cfg.hybrid.updates_per_env_step;
        let starts = self
            .rl
            .as_ref()
            .map_or(0, |rl| rl.learner.collection().learning_starts as u64);
        // Without a learner's episode the generation ends with its ES steps;
        // CEM-RL takes its gradient steps before the episodes, not between.
        let cem = self.cfg.algo.is_cem_rl();
        let ends_here =
            self.rl.is_none() || cem || self.budget_left(g.start_step + g.es_steps) == Some(0);
        for k in 1..=g.es_steps {
            let j = g.start_step + k;
            self.c.total_steps = j;
            if let Some(rl) = self.rl.as_mut().filter(|_| !cem)
                && j > starts
            {
                self.c.update_debt += upe;
                if self.c.update_debt >= 1.0 {
                    let g0 = Instant::now();
                    rl.buffer.hide_newest((g.es_steps - k) as usize);
                    while self.c.update_debt >= 1.0 {
                        let um = rl
                            .learner
                            .update(&rl.buffer, &mut self.rng_update)
                            .map_err(|e| learner_error(rl.learner.kind(), e))?;
                        g.add_update(&um);
                        self.c.update_debt -= 1.0;
                    }
                    rl.buffer.hide_newest(0);
                    g.gradient_s += g0.elapsed().as_secs_f64();
                }
            }
            if self.is_eval_point(j) {
                let which = if ends_here && k == g.es_steps {
                    EsMean::Current
                } else {
                    EsMean::Before
                };
                self.evaluate_into(g, j, which)?;
            }
        }
        Ok(())
    }

    /// Line 29, `es-to-rl`: the best candidate of the generation becomes the
    /// SAC actor's deterministic part (its log-std head is kept, its Adam
    /// moments reset).
    pub(super) fn inject_es_to_rl(&mut self, g: &Generation, r: &Rollouts) -> Result<(), ErlError> {
        if !self.injection(g, InjectionMode::EsToRl) || r.cut() {
            return Ok(());
        }
        let rl = self.rl.as_mut().ok_or_else(|| no_learner(&self.cfg))?;
        let bi = r
            .returns()
            .iter()
            .enumerate()
            .max_by(|a, b| a.1.total_cmp(b.1))
            .map(|(i, _)| i)
            .unwrap_or(0);
        let mut flat = rl.learner.actor_flat_f64();
        flat[..self.det_dim].copy_from_slice(&r.candidates[bi]);
        rl.learner.set_actor_flat_f64(&flat)?;
        rl.learner.reset_actor_optimizer();
        Ok(())
    }

    /// Lines 22-23, and SAC alone: the SAC actor's stochastic episode into the
    /// buffer, with SAC's own gradient steps. This is the one SAC collection
    /// loop of the project, and it follows Stable-Baselines3's `SAC`:
    /// - step j's action is uniform in `[low, high)` while j ≤
    ///   `learner.learning_starts` (SB3: `num_timesteps < learning_starts`, counted
    ///   before the step), from its own stream (SB3: the action space's
    ///   generator), else the stochastic policy's (stream `POLICY`);
    /// - after step j, when j > `learner.learning_starts` and j is a multiple of
    ///   `learner.train_freq`, `learner.gradient_steps` updates; batches are drawn
    ///   with replacement from what the buffer holds (SB3 samples before the
    ///   buffer holds a batch too), from the update stream (SB3: NumPy's
    ///   generator for batches, torch's for the reparameterisation noise;
    ///   here one stream, `REPLAY`, for both);
    /// - evaluations on the step grid are made right after the updates of
    ///   their step.
    ///
    /// `j` counts every environment step of the run, the ES episodes' too.
    /// Under [`Budget::Exact`] the episode ends at step `steps` (a
    /// truncation), and is not played when the ES episodes took the budget.
    pub(super) fn learner_episode(&mut self, g: &mut Generation) -> Result<(), ErlError> {
        let last = self
            .budget_left(self.c.total_steps)
            .map(|left| self.c.total_steps + left);
        if last == Some(self.c.total_steps) {
            return Ok(());
        }
        let t0 = Instant::now();
        let mut grad_time = 0.0;
        let mut eval_time = 0.0;
        let seed = episode_seed(self.cfg.seed, &[streams::ENV_RESET, g.t, SAC_EPISODE_SLOT]);
        let rl = self.rl.as_mut().ok_or_else(|| no_learner(&self.cfg))?;
        let kind = rl.learner.kind();
        let rules = rl.learner.collection();
        let mut obs = rl.env.reset(seed);
        let at =
            |e: rpsa_envs::EnvError, j: u64| ErlError::Data(format!("{e}; the run's step {j}"));
        let space = rl.env.action_space().clone();
        let (mut ret, mut len) = (0.0, 0u64);
        let noise_std = self.cfg.reward_noise_std;
        let mut noise_rng = reward_noise_rng(self.cfg.seed, g.t, SAC_EPISODE_SLOT);
        let starts = rules.learning_starts as u64;
        let train_freq = rules.train_freq.max(1) as u64;
        loop {
            let j = self.c.total_steps + 1;
            let rl = self.rl.as_mut().ok_or_else(|| no_learner(&self.cfg))?;
            // The reset's observation: before the learner acts on it, else
            // once the environment took a step (see rpsa_envs::rollout's
            // episode loop: a foreign environment that failed to reset says
            // so at that step).
            let check_reset = |env: &dyn rpsa_envs::Env, obs: &[f64]| {
                check_finite(env, obs, 0, None).map_err(|e| at(e, j - 1))
            };
            if len == 0 && j > starts {
                check_reset(rl.env.as_ref(), &obs)?;
            }
            let action: Vec<f64> = if j <= starts {
                (0..space.dim())
                    .map(|d| self.rng_warmup.random_range(space.low[d]..space.high[d]))
                    .collect()
            } else {
                rl.learner.act(&obs, &mut self.rng_act)?
            };
            let mut step = rl.env.step(&action)?;
            if len == 0 && j <= starts {
                check_reset(rl.env.as_ref(), &obs)?;
            }
            check_finite(
                rl.env.as_ref(),
                &step.obs,
                len as usize + 1,
                Some(step.reward),
            )
            .map_err(|e| at(e, j))?;
            if self.tamper_after.is_some_and(|s| j > s) {
                step.reward += TAMPER;
            }
            if noise_std > 0.0 {
                step.reward += noise_std * noise_rng.sample::<f64, _>(StandardNormal);
            }
            rl.buffer
                .push(&obs, &action, step.reward, &step.obs, step.terminated)?;
            ret += step.reward;
            len += 1;
            self.c.total_steps = j;
            if j > starts && j.is_multiple_of(train_freq) {
                let g0 = Instant::now();
                for _ in 0..rules.gradient_steps {
                    let um = rl
                        .learner
                        .update(&rl.buffer, &mut self.rng_update)
                        .map_err(|e| learner_error(kind, e))?;
                    g.add_update(&um);
                }
                grad_time += g0.elapsed().as_secs_f64();
            }
            let done = step.terminated || step.truncated;
            let at_budget = last == Some(j);
            if self.is_eval_point(j) {
                let e0 = Instant::now();
                let which = if done || at_budget {
                    EsMean::Current
                } else {
                    EsMean::Before
                };
                self.evaluate_into(g, j, which)?;
                eval_time += e0.elapsed().as_secs_f64();
            }
            if done {
                break;
            }
            if at_budget {
                g.cut += 1;
                g.metrics.set("charts/cut_episodes", g.cut as f64);
                break;
            }
            obs = step.obs;
        }
        self.c.episodes += 1;
        g.episodes.push(EpisodeRecord {
            source: kind,
            index: None,
            ret,
            len,
            step: self.c.total_steps,
        });
        let rl = self.rl.as_ref().ok_or_else(|| no_learner(&self.cfg))?;
        g.metrics
            .set(format!("charts/{kind}_return"), ret)
            .set(format!("charts/{kind}_length"), len as f64);
        g.metrics.extend(&rl.learner.episode_metrics());
        g.sac_episode_s += t0.elapsed().as_secs_f64() - grad_time - eval_time;
        g.gradient_s += grad_time;
        Ok(())
    }

    /// One generation of CEM-RL (Pourchot & Sigaud 2019, Algorithm 1):
    /// 1. the ES (the CEM) samples λ candidates around its mean;
    /// 2. once the steps taken pass `learning_starts` and a generation has
    ///    been played, each of the first ⌊λ/2⌋ candidates is trained by the
    ///    learner ([`rpsa_agents::OffPolicyLearner::train_member`]): the shared
    ///    critic takes (last generation's steps)/⌊λ/2⌋ steps with it as the
    ///    policy, then the candidate takes as many actor steps as the last
    ///    generation's steps; the trained actor replaces the candidate
    ///    (`inject`, unclipped for the CEM);
    /// 3. every candidate plays one deterministic episode, its transitions
    ///    into the buffer, and the ES is told their returns;
    /// 4. the evaluations on the grid inside the episodes deploy the mean
    ///    sampled around, the one at the generation's end the new mean.
    ///
    /// The gradient steps use only transitions of earlier generations, so
    /// an evaluation labelled s uses nothing after step s.
    pub(super) fn cem_rl_generation(&mut self, g: &mut Generation) -> Result<Metrics, ErlError> {
        let es = self.es.as_mut().ok_or_else(|| no_learner(&self.cfg))?;
        let rl = self.rl.as_mut().ok_or_else(|| no_learner(&self.cfg))?;
        g.mean_before = Some(es.mean().to_vec());
        let generation = es.generation();
        let mut pop: Vec<Vec<f64>> = es.ask().iter().map(|x| x.to_vec()).collect();
        let lambda = pop.len();
        let n_grad = lambda / 2;
        let prev = self.c.prev_gen_steps as usize;
        let starts = rl.learner.collection().learning_starts as u64;
        if self.c.total_steps > starts && prev > 0 {
            let g0 = Instant::now();
            let critic_steps = prev / n_grad.max(1);
            let mean = g.mean_before.clone().unwrap_or_default();
            for (i, x) in pop.iter_mut().enumerate().take(n_grad) {
                let mut full = rl.learner.actor_flat_f64();
                full[..self.det_dim].copy_from_slice(x);
                let (trained, m) = rl
                    .learner
                    .train_member(&full, critic_steps, prev, &rl.buffer, &mut self.rng_update)
                    .map_err(|e| learner_error(rl.learner.kind(), e))?;
                let trained = &trained[..self.det_dim];
                // A strategy that shortens a foreign step keeps m + f·(x − m).
                let f = es.inject(i, trained)?;
                for ((xi, &ti), &mi) in x.iter_mut().zip(trained).zip(&mean) {
                    *xi = if f == 1.0 { ti } else { mi + f * (ti - mi) };
                }
                g.add_updates(&m, critic_steps as u64);
            }
            g.metrics.set("charts/trained_members", n_grad as f64);
            g.gradient_s += g0.elapsed().as_secs_f64();
        }
        let ta = Instant::now();
        let mut policies = Vec::with_capacity(lambda);
        for (i, x) in pop.iter().enumerate() {
            policies.push(candidate_policy(&self.layout, x, generation, i)?);
        }
        g.ask_s += ta.elapsed().as_secs_f64();
        let seed = self.cfg.seed;
        let jobs: Vec<Job> = policies
            .iter()
            .enumerate()
            .map(|(i, p)| Job {
                policy: p,
                seed: episode_seed(seed, &[streams::ENV_RESET, g.t, i as u64]),
                candidate: Some(i),
            })
            .collect();
        let tr = Instant::now();
        let mut episodes = self.play(&jobs, true, Some(generation))?;
        g.rollout_s += tr.elapsed().as_secs_f64();
        self.take_es_episodes(g, &mut episodes, lambda)?;
        let complete = episodes.len();
        let r = Rollouts {
            episodes,
            lambda,
            candidates: Vec::new(),
            injected: None,
            complete,
        };
        self.tell(g, &r)?;
        self.es_steps_updates_and_evaluations(g)?;
        self.c.prev_gen_steps = g.es_steps;
        self.log_generation(g)
    }

    /// Writes the generation's metrics and timing records; returns the metrics record.
    pub(super) fn log_generation(&mut self, g: &mut Generation) -> Result<Metrics, ErlError> {
        self.c.updates += g.updates;
        let mut m = std::mem::take(&mut g.metrics);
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
        check_record(METRICS_FILE, &rec, g.t)?;
        self.logs.write_metrics(&rec)?;
        let wall = self.c.wall_before + self.started.elapsed().as_secs_f64();
        let mut tm = Metrics::new();
        tm.set("step", self.c.total_steps as f64)
            .set("time/wall_s", wall)
            .set("time/rollout_s", g.rollout_s)
            .set("time/ask_s", g.ask_s)
            .set("time/es_update_s", g.es_s)
            .set("time/sac_episode_s", g.sac_episode_s)
            .set("time/gradient_s", g.gradient_s)
            .set("time/eval_s", g.eval_s);
        if let Some(d) = self.dist_stats() {
            // Cumulative, through rank 0 (timing.jsonl only: the other files
            // do not depend on the layout).
            tm.set("dist/ranks", d.ranks as f64)
                .set("dist/bytes_sent", d.bytes_sent as f64)
                .set("dist/bytes_received", d.bytes_received as f64)
                .set("dist/remote_episodes", d.remote_episodes as f64);
        }
        self.logs.write_timing(&tm)?;
        // A TensorBoard watching the run sees each generation as it ends.
        self.logs.flush()?;
        Ok(rec)
    }

    /// Whether step `s` is on the evaluation grid: 0, the multiples of
    /// `eval.every_steps`, and the budget `steps`.
    pub(super) fn is_eval_point(&self, s: u64) -> bool {
        s.is_multiple_of(self.cfg.eval.every_steps) || s == self.cfg.steps
    }

    fn evaluate_into(&mut self, g: &mut Generation, s: u64, which: EsMean) -> Result<(), ErlError> {
        let e0 = Instant::now();
        let es_mean = match (which, &g.mean_before) {
            (EsMean::Before, Some(m)) => Some(m.clone()),
            _ => self.es.as_ref().map(|es| es.mean().to_vec()),
        };
        let rec = self.evaluate(s, es_mean.as_deref())?;
        g.evals.push(rec);
        g.eval_s += e0.elapsed().as_secs_f64();
        Ok(())
    }

    /// The evaluation labelled `s`: deterministic episodes of the policies the
    /// algorithm deploys as they stand after exactly `s` environment steps
    /// (`es_mean`: the ES mean to deploy; the SAC actor as it is now).
    ///
    /// - Each policy plays `eval.episodes` **test** episodes, from reset seeds
    ///   of the stream `(EVAL, s)`: `eval/es_mean`, `eval/sac` and their `_std`.
    /// - A hybrid deploys one of its two policies: the one with the higher
    ///   mean return over `eval.select_episodes` **selection** episodes, from
    ///   the stream `(EVAL_SELECT, s)`, held out from the test episodes
    ///   (`select/es_mean`, `select/sac`; ties go to SAC). `eval/return` is the
    ///   chosen policy's test return, `eval/chose_sac` says which.
    /// - With one policy, `eval/return` is its test return.
    pub(super) fn evaluate(
        &mut self,
        s: u64,
        es_mean: Option<&[f64]>,
    ) -> Result<Metrics, ErlError> {
        let mut candidates: Vec<(&str, FlatPolicy)> = Vec::new();
        if let Some(m) = es_mean {
            candidates.push(("es_mean", FlatPolicy::from_f64(self.layout.clone(), m)?));
        }
        // CEM-RL reports its CEM mean, as its paper does (the learner's actor
        // is only the last population member it trained).
        if let Some(rl) = self.rl.as_ref().filter(|_| !self.cfg.algo.is_cem_rl()) {
            candidates.push((rl.learner.kind(), rl.learner.flat_policy()?));
        }
        let seeds = |stream: u64, n: usize| -> Vec<u64> {
            (0..n as u64)
                .map(|e| episode_seed(self.cfg.seed, &[stream, s, e]))
                .collect()
        };
        let test_seeds = seeds(streams::EVAL, self.cfg.eval.episodes);
        let select_seeds = seeds(streams::EVAL_SELECT, self.cfg.eval.select_episodes);
        let mut rec = Metrics::new();
        rec.set("step", s as f64).set("grid_step", s as f64);
        let mut tested: Vec<(&str, f64, f64)> = Vec::new();
        for (name, policy) in &candidates {
            let (mean, std) = self.episodes_mean(policy, &test_seeds)?;
            rec.set(format!("eval/{name}"), mean)
                .set(format!("eval/{name}_std"), std);
            tested.push((name, mean, std));
        }
        let chosen = if candidates.len() == 2 {
            let kind = candidates[1].0;
            let (es_sel, _) = self.episodes_mean(&candidates[0].1, &select_seeds)?;
            let (rl_sel, _) = self.episodes_mean(&candidates[1].1, &select_seeds)?;
            rec.set("select/es_mean", es_sel)
                .set(format!("select/{kind}"), rl_sel);
            let es_wins = es_sel > rl_sel;
            rec.set(
                format!("eval/chose_{kind}"),
                if es_wins { 0.0 } else { 1.0 },
            );
            if es_wins { 0 } else { 1 }
        } else {
            0
        };
        let (name, mean, std) = tested[chosen];
        rec.set("eval/return", mean).set("eval/return_std", std);
        self.c.deployed = name.to_string();
        self.c.last_eval_step = Some(s);
        check_record(EVAL_FILE, &rec, self.c.generation)?;
        self.logs.write_eval(&rec)?;
        Ok(rec)
    }

    /// Mean and standard deviation of the returns of deterministic episodes
    /// of `policy` from `seeds`.
    fn episodes_mean(
        &mut self,
        policy: &FlatPolicy,
        seeds: &[u64],
    ) -> Result<(f64, f64), ErlError> {
        let jobs: Vec<Job> = seeds
            .iter()
            .map(|&seed| Job {
                policy,
                seed,
                candidate: None,
            })
            .collect();
        let eps = self.play(&jobs, false, None)?;
        let rets: Vec<f64> = eps.iter().map(|e| e.ret).collect();
        Ok(mean_std(&rets))
    }
}

/// A learner's error, with the learner's kind in front where it is a
/// numerical fault of an update (a non-finite loss, gradient or parameter,
/// each naming its network and the update).
/// `charts/best_return` and `charts/mean_return` of a generation's returns.
fn return_charts(m: &mut Metrics, returns: &[f64]) {
    let (mean_ret, _) = mean_std(returns);
    let best = returns.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    m.set("charts/best_return", best)
        .set("charts/mean_return", mean_ret);
}

fn learner_error(kind: &str, e: rpsa_agents::RlError) -> ErlError {
    use rpsa_agents::RlError as E;
    match e {
        E::NonFiniteLoss { .. }
        | E::NonFiniteGradient { .. }
        | E::NonFiniteParameter { .. }
        | E::Poisoned(_) => ErlError::Data(format!("{kind}: {e}")),
        e => e.into(),
    }
}

/// Metrics an ES logs as NaN (`null` in JSON) where they are not defined:
/// the rank statistics against the generation before (R1-ES's q, RPSA's r)
/// in the first generation, which has none; RM-ES's gap between its paths
/// with fewer than two. NaN in them says "not defined", never a fault.
pub(super) const UNDEFINED_AS_NAN: &[&str] = &["es/q", "es/rpsa_r", "es/paths_min_gap"];

/// A record about to be written to `file` in generation `t`: every value
/// finite (JSON has no NaN or infinity; serde_json would write `null`), but
/// NaN in the [`UNDEFINED_AS_NAN`] keys. A non-finite value is an error
/// naming the file, the key, the value and the record's step, and nothing
/// is written.
pub(super) fn check_record(file: &str, rec: &Metrics, t: u64) -> Result<(), ErlError> {
    let undefined = |k: &str, v: f64| v.is_nan() && UNDEFINED_AS_NAN.contains(&k);
    let bad = rec
        .entries
        .iter()
        .find(|(k, v)| !(v.is_finite() || undefined(k, *v)));
    match bad {
        Some((k, v)) => Err(ErlError::Data(format!(
            "{file}: {k} = {v} at step {} (generation {t}) is not finite; the record is not \
             written",
            rec.get("step").unwrap_or(f64::NAN)
        ))),
        None => Ok(()),
    }
}

/// Candidate `i` of ES generation `t` as a policy; a candidate beyond f32's
/// range (a σ that grew without bound) is an error that names the ES, the
/// generation and the candidate.
fn candidate_policy(
    layout: &rpsa_agents::ActorLayout,
    x: &[f64],
    t: u64,
    i: usize,
) -> Result<FlatPolicy, ErlError> {
    if let Some(j) = x
        .iter()
        .position(|v| !v.is_finite() || v.abs() > f32::MAX as f64)
    {
        return Err(ErlError::Data(format!(
            "ES: candidate {i} of generation {t} has coordinate {j} = {:e}, beyond an actor's \
             f32 range (es.sigma0 or the step size too large?)",
            x[j]
        )));
    }
    Ok(FlatPolicy::from_f64(layout.clone(), x)?)
}

/// [`Budget::Exact`]: cuts `episodes`, counted in job order, to `left` steps
/// in all. Each keeps the steps left when its turn comes (all of its own, or
/// the rest of the budget, or none), so the cut depends on the episodes
/// alone; a cut one is a truncation whose return is that of its kept steps.
/// Returns how many episodes, from the first, are whole. An episode to cut
/// must have been recorded (its rewards give the kept steps' return).
pub(super) fn cut_to_budget(episodes: &mut [Episode], mut left: u64) -> Result<usize, ErlError> {
    let mut whole = episodes.len();
    for (i, ep) in episodes.iter_mut().enumerate() {
        let n = ep.len as u64;
        if n <= left {
            left -= n;
            continue;
        }
        whole = whole.min(i);
        let keep = left as usize;
        left = 0;
        let tr = ep.transitions.as_mut().ok_or_else(|| {
            ErlError::Data(format!(
                "episode {i} of the generation passes the budget but was not recorded: \
                 cannot cut it"
            ))
        })?;
        let (od, ad) = (tr.obs_dim, tr.act_dim);
        tr.obs.truncate(keep * od);
        tr.actions.truncate(keep * ad);
        tr.rewards.truncate(keep);
        tr.next_obs.truncate(keep * od);
        tr.terminated.truncate(keep);
        ep.ret = tr.rewards.iter().fold(0.0, |a, r| a + r);
        ep.len = keep;
        ep.terminated = false;
        ep.truncated = true;
    }
    Ok(whole)
}

/// The stream of the reward noise of the episode in `slot` of generation `t`
/// (`reward_noise_std`): its own, so that no other draw of the run depends
/// on the noise level.
pub(super) fn reward_noise_rng(seed: u64, t: u64, slot: u64) -> rpsa_core::Rng {
    rpsa_core::derive_rng(seed, &[streams::REWARD_NOISE, t, slot])
}

/// Adds `std · ε_k`, ε_k ~ N(0, 1) drawn in step order from `rng`, to the
/// reward of every step k of `ep` (to its recorded transitions, when it has
/// them) and their sum to its return.
pub(super) fn add_reward_noise(ep: &mut Episode, std: f64, rng: &mut rpsa_core::Rng) {
    let mut sum = 0.0;
    match ep.transitions.as_mut() {
        Some(tr) => {
            for r in tr.rewards.iter_mut() {
                let e = std * rng.sample::<f64, _>(StandardNormal);
                *r += e;
                sum += e;
            }
        }
        None => {
            for _ in 0..ep.len {
                sum += std * rng.sample::<f64, _>(StandardNormal);
            }
        }
    }
    ep.ret += sum;
}

/// What [`Trainer::tamper_after`] adds to the reward of every step after its
/// bound: far more than any task's reward, so that any use of such a step
/// shows.
pub(super) const TAMPER: f64 = 1000.0;

/// Adds [`TAMPER`] to the reward of every transition counted after step
/// `after` (the episodes' steps are counted in job order from `start`).
fn tamper(episodes: &mut [Episode], start: u64, after: u64) {
    let mut j = start;
    for ep in episodes.iter_mut() {
        let n = ep.len as u64;
        let first = j + 1;
        j += n;
        if j <= after {
            continue;
        }
        // Steps first..=j; those > after are tampered.
        let from = after.saturating_sub(first - 1).min(n) as usize;
        let hit = ep.len - from;
        ep.ret += TAMPER * hit as f64;
        if let Some(tr) = ep.transitions.as_mut() {
            for r in &mut tr.rewards[from..] {
                *r += TAMPER;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::TrainConfig;
    use crate::{Algo, InjectionMode};

    fn trainer(algo: Algo, sets: &[&str]) -> (tempfile::TempDir, Trainer) {
        let mut all: Vec<String> = [
            "sac.hidden=[8, 8]",
            "sac.batch_size=16",
            "sac.learning_starts=100",
            "sac.buffer_size=5000",
            "eval.every_steps=100000",
            "eval.episodes=1",
            "es.r1es.lambda=4",
            "threads=2",
        ]
        .iter()
        .map(|s| s.to_string())
        .collect();
        all.extend(sets.iter().map(|s| s.to_string()));
        let cfg = TrainConfig::resolve(
            TrainConfig::preset(algo, "Pendulum-v1", 100_000, 3),
            None,
            &all,
        )
        .unwrap();
        let tmp = tempfile::tempdir().unwrap();
        let t = Trainer::create(cfg, &tmp.path().join("run")).unwrap();
        (tmp, t)
    }

    #[test]
    fn ask_and_rollouts_plays_lambda_candidates_and_the_injected_actor() {
        let (_d, mut t) = trainer(Algo::R1esRl, &[]);
        let mut g = Generation::new(0, 1, 0);
        let r = t.ask_and_rollouts(&mut g).unwrap();
        assert_eq!(r.lambda, 4);
        assert_eq!(r.episodes.len(), 5, "4 candidates + the injected SAC actor");
        assert!(r.injected.is_some());
        assert_eq!(g.es_steps, 1000);
        let buffer = &t.rl.as_ref().unwrap().buffer;
        assert_eq!(buffer.len(), 1000, "every ES transition is in the buffer");
        assert_eq!(
            g.mean_before.as_deref(),
            Some(t.es.as_ref().unwrap().mean())
        );
        // Steps are counted by the phase that takes the owed updates.
        assert_eq!(t.c.total_steps, 0);
        // Not a sync generation (ω = 2, t = 1): no injected actor.
        let (_d, mut t) = trainer(Algo::R1esRl, &["hybrid.omega=2"]);
        let mut g = Generation::new(1, 2, 0);
        assert_eq!(t.ask_and_rollouts(&mut g).unwrap().episodes.len(), 4);
    }

    #[test]
    fn a_generation_lists_its_training_episodes_in_step_order() {
        let (_d, mut t) = trainer(Algo::RpsaRl, &[]);
        for _ in 0..2 {
            let start = t.c.total_steps;
            let (m, _, eps) = t.generation().unwrap();
            // λ candidates (RPSA may change λ after the first), the injected
            // actor, the learner's episode.
            let lambda = eps.len() - 2;
            assert!(lambda >= 2, "{eps:?}");
            for (i, e) in eps[..lambda].iter().enumerate() {
                assert_eq!((e.source, e.index), ("es", Some(i)));
            }
            assert_eq!((eps[lambda].source, eps[lambda].index), ("injected", None));
            assert_eq!(
                (eps[lambda + 1].source, eps[lambda + 1].index),
                ("sac", None)
            );
            let mut step = start;
            for e in &eps {
                step += e.len;
                assert_eq!(e.step, step);
            }
            assert_eq!(step, t.c.total_steps);
            let best = eps[..lambda].iter().map(|e| e.ret).fold(f64::MIN, f64::max);
            assert_eq!(m.get("charts/best_return"), Some(best));
            assert_eq!(m.get("charts/injected_return"), Some(eps[lambda].ret));
            assert_eq!(m.get("charts/sac_return"), Some(eps[lambda + 1].ret));
        }
    }

    #[test]
    fn tell_updates_the_es_and_logs_the_injection() {
        let (_d, mut t) = trainer(Algo::RpsaRl, &[]);
        let mut g = Generation::new(0, 1, 0);
        let r = t.ask_and_rollouts(&mut g).unwrap();
        let before = t.es.as_ref().unwrap().mean().to_vec();
        t.tell(&mut g, &r).unwrap();
        let es = t.es.as_ref().unwrap();
        assert_eq!(es.generation(), 1);
        assert_ne!(es.mean(), &before[..]);
        assert_eq!(g.metrics.get("es/lambda"), Some(4.0));
        assert_eq!(
            g.metrics.get("charts/injected_return"),
            Some(r.episodes[4].ret)
        );
        let best = r.returns().into_iter().fold(f64::MIN, f64::max);
        assert_eq!(g.metrics.get("charts/best_return"), Some(best));
        // Through Maximize, es/best_f is the best return in the caller's sign.
        assert!(g.metrics.get("es/best_f").unwrap() >= best);
    }

    #[test]
    fn owed_updates_follow_the_es_steps_after_learning_starts() {
        let (_d, mut t) = trainer(Algo::R1esRl, &["hybrid.updates_per_env_step=0.5"]);
        let mut g = Generation::new(0, 1, 0);
        let r = t.ask_and_rollouts(&mut g).unwrap();
        t.tell(&mut g, &r).unwrap();
        t.es_steps_updates_and_evaluations(&mut g).unwrap();
        assert_eq!(t.c.total_steps, 1000);
        // Steps 101..=1000 owe 0.5 each: 450 gradient steps.
        assert_eq!(g.updates, 450);
        assert_eq!(t.rl.as_ref().unwrap().buffer.visible_len(), 1000);
        // R1-ES alone: no buffer, no update, the steps are counted all the same.
        let (_d, mut t) = trainer(Algo::R1es, &[]);
        let mut g = Generation::new(0, 1, 0);
        let r = t.ask_and_rollouts(&mut g).unwrap();
        t.tell(&mut g, &r).unwrap();
        t.es_steps_updates_and_evaluations(&mut g).unwrap();
        assert_eq!((t.c.total_steps, g.updates), (800, 0));
    }

    #[test]
    fn es_to_rl_copies_the_best_candidate_into_the_actor() {
        let (_d, mut t) = trainer(Algo::R1esRl, &["hybrid.injection=es-to-rl"]);
        assert_eq!(t.cfg.hybrid.injection, InjectionMode::EsToRl);
        let mut g = Generation::new(0, 1, 0);
        let r = t.ask_and_rollouts(&mut g).unwrap();
        assert_eq!(r.episodes.len(), 4, "es-to-rl plays no extra episode");
        let log_std_before = t.rl.as_ref().unwrap().learner.actor_flat_f64()[t.det_dim..].to_vec();
        t.inject_es_to_rl(&g, &r).unwrap();
        let best = r
            .returns()
            .iter()
            .enumerate()
            .max_by(|a, b| a.1.total_cmp(b.1))
            .unwrap()
            .0;
        let flat = t.rl.as_ref().unwrap().learner.actor_flat_f64();
        let det: Vec<f32> = flat[..t.det_dim].iter().map(|&x| x as f32).collect();
        let want: Vec<f32> = r.candidates[best].iter().map(|&x| x as f32).collect();
        assert_eq!(det, want);
        assert_eq!(flat[t.det_dim..], log_std_before[..], "log-std head kept");
    }

    #[test]
    fn sac_episode_warms_up_then_updates_after_learning_starts() {
        let (_d, mut t) = trainer(Algo::Sac, &["sac.learning_starts=150"]);
        let mut g = Generation::new(0, 1, 0);
        t.learner_episode(&mut g).unwrap();
        assert_eq!(t.c.total_steps, 200);
        // SB3: an update follows step j when j > learning_starts: 151..=200.
        assert_eq!(g.updates, 50);
        assert_eq!(g.metrics.get("charts/sac_length"), Some(200.0));
        // Warm-up actions are uniform in [low, high) = [-2, 2).
        let b =
            t.rl.as_ref()
                .unwrap()
                .buffer
                .sample(2000, &mut rpsa_core::derive_rng(0, &[1]))
                .unwrap();
        assert!(b.actions.iter().all(|&a| (-2.0..2.0).contains(&a)));
        // train_freq 4: updates after steps 152, 156, ..., 400 (63 of them, 2 each).
        let (_d, mut t) = trainer(
            Algo::Sac,
            &[
                "sac.learning_starts=150",
                "sac.train_freq=4",
                "sac.gradient_steps=2",
            ],
        );
        let mut g = Generation::new(0, 1, 0);
        t.learner_episode(&mut g).unwrap();
        t.learner_episode(&mut g).unwrap();
        assert_eq!(g.updates, 2 * ((400 - 152) / 4 + 1));
    }

    #[test]
    fn cut_to_budget_keeps_whole_episodes_then_the_rest_of_the_budget() {
        let (_d, mut t) = trainer(Algo::R1esRl, &[]);
        let mut g = Generation::new(0, 1, 0);
        let r = t.ask_and_rollouts(&mut g).unwrap();
        let mut eps = r.episodes.clone();
        // 5 episodes of 200 steps: two whole, one of 137, two of none.
        assert_eq!(cut_to_budget(&mut eps, 537).unwrap(), 2);
        let lens: Vec<usize> = eps.iter().map(|e| e.len).collect();
        assert_eq!(lens, [200, 200, 137, 0, 0]);
        assert_eq!(eps[..2], r.episodes[..2]);
        let (whole, cut) = (&r.episodes[2], &eps[2]);
        let tr = cut.transitions.as_ref().unwrap();
        let full = whole.transitions.as_ref().unwrap();
        assert_eq!(tr.len(), 137);
        assert_eq!(tr.rewards[..], full.rewards[..137]);
        assert_eq!(tr.next_obs[..], full.next_obs[..137 * 3]);
        assert_eq!(cut.ret, full.rewards[..137].iter().sum::<f64>());
        assert!(cut.truncated && !cut.terminated);
        // A budget the episodes fit cuts nothing; an unrecorded episode cannot be cut.
        let mut eps = r.episodes.clone();
        assert_eq!(cut_to_budget(&mut eps, 1000).unwrap(), 5);
        assert_eq!(eps, r.episodes);
        eps[0].transitions = None;
        let e = cut_to_budget(&mut eps, 10).unwrap_err().to_string();
        assert!(e.contains("episode 0") && e.contains("not recorded"), "{e}");
    }

    #[test]
    fn a_non_finite_metric_is_refused_before_it_is_written() {
        let (d, mut t) = trainer(Algo::R1es, &[]);
        let path = d.path().join("run").join(METRICS_FILE);
        let mut g = Generation::new(0, 1, 0);
        g.metrics.set("es/q", f64::NAN);
        t.log_generation(&mut g).unwrap();
        t.logs.sync().unwrap();
        let first = std::fs::read_to_string(&path).unwrap();
        assert!(first.contains("\"es/q\":null"), "{first}");
        // Infinity there, and NaN or infinity anywhere else, are errors naming the key.
        for (key, t_, values) in [
            ("es/q", 1, &[f64::INFINITY][..]),
            ("charts/best_return", 0, &[f64::NAN, f64::INFINITY][..]),
        ] {
            for &v in values {
                let mut g = Generation::new(t_, 1, 0);
                g.metrics.set(key, v);
                let e = t.log_generation(&mut g).unwrap_err().to_string();
                assert!(
                    e.contains(METRICS_FILE) && e.contains(&format!("{key} = {v}")),
                    "{e}"
                );
                assert!(e.contains(&format!("generation {t_}")), "{e}");
            }
        }
        t.logs.sync().unwrap();
        assert_eq!(std::fs::read_to_string(&path).unwrap(), first);
        let mut rec = Metrics::new();
        rec.set("step", 5.0).set("eval/return", f64::NEG_INFINITY);
        let e = check_record(EVAL_FILE, &rec, 0).unwrap_err().to_string();
        assert!(
            e.contains("eval.jsonl: eval/return = -inf at step 5"),
            "{e}"
        );
    }

    #[test]
    fn evaluate_labels_the_record_with_its_step() {
        let (_d, mut t) = trainer(Algo::R1esRl, &["eval.episodes=2", "eval.select_episodes=3"]);
        let m = t.es.as_ref().unwrap().mean().to_vec();
        let rec = t.evaluate(1234, Some(&m)).unwrap();
        assert_eq!(rec.get("step"), Some(1234.0));
        assert_eq!(rec.get("grid_step"), Some(1234.0));
        for k in [
            "eval/es_mean",
            "eval/sac",
            "select/es_mean",
            "select/sac",
            "eval/return",
        ] {
            assert!(rec.get(k).is_some_and(f64::is_finite), "{k}");
        }
        assert_eq!(t.c.last_eval_step, Some(1234));
        assert!(t.is_eval_point(0) && t.is_eval_point(200_000) && t.is_eval_point(100_000));
        assert!(!t.is_eval_point(1234));
    }

    #[test]
    fn reward_noise_has_its_own_stream_and_spares_evaluations() {
        let noisy = ["reward_noise_std=3.0"];
        let (_a, mut clean) = trainer(Algo::R1esRl, &[]);
        let (_b, mut n1) = trainer(Algo::R1esRl, &noisy);
        let (_c, mut n2) = trainer(Algo::R1esRl, &noisy);
        let run = |t: &mut Trainer| {
            let mut g = Generation::new(0, 1, 0);
            t.ask_and_rollouts(&mut g).unwrap()
        };
        let (rc, r1, r2) = (run(&mut clean), run(&mut n1), run(&mut n2));
        // The same seed gives the same noise.
        assert_eq!(r1.returns(), r2.returns());
        for ((c, e), k) in rc.episodes.iter().zip(&r1.episodes).zip(0u64..) {
            // The episodes themselves are the same (no other stream moved) ...
            assert_eq!(c.len, e.len);
            let (tc, te) = (
                c.transitions.as_ref().unwrap(),
                e.transitions.as_ref().unwrap(),
            );
            assert_eq!(tc.obs, te.obs);
            assert_eq!(tc.actions, te.actions);
            // ... and each step's reward moved by 3·ε from the episode's own stream.
            let slot = if (k as usize) < rc.lambda {
                k
            } else {
                INJECT_SLOT
            };
            let mut rng = reward_noise_rng(3, 0, slot);
            let mut sum = 0.0;
            for (rc, re) in tc.rewards.iter().zip(&te.rewards) {
                let eps = 3.0 * rng.sample::<f64, _>(StandardNormal);
                assert_eq!(*re, rc + eps);
                sum += eps;
            }
            assert!(sum.abs() > 1e-9);
            assert!((e.ret - (c.ret + sum)).abs() < 1e-9 * (1.0 + c.ret.abs()));
        }
        // The buffer holds the noisy rewards of the same transitions.
        let draw = |t: &Trainer| {
            t.rl.as_ref()
                .unwrap()
                .buffer
                .sample(64, &mut rpsa_core::derive_rng(1, &[2]))
                .unwrap()
        };
        let (bc, bn) = (draw(&clean), draw(&n1));
        assert_eq!(bc.obs, bn.obs);
        assert_ne!(bc.rewards, bn.rewards);
        // SAC's own episode (all warm-up): same actions, noisy rewards.
        let (_d, mut sc) = trainer(Algo::Sac, &["sac.learning_starts=1000"]);
        let (_e, mut sn) = trainer(
            Algo::Sac,
            &["sac.learning_starts=1000", "reward_noise_std=3.0"],
        );
        for t in [&mut sc, &mut sn] {
            t.learner_episode(&mut Generation::new(0, 1, 0)).unwrap();
        }
        let (bc, bn) = (draw(&sc), draw(&sn));
        assert_eq!((&bc.obs, &bc.actions), (&bn.obs, &bn.actions));
        assert_ne!(bc.rewards, bn.rewards);
        // Evaluation and selection episodes see the noise-free reward.
        let m = clean.es.as_ref().unwrap().mean().to_vec();
        let (ec, en) = (
            clean.evaluate(0, Some(&m)).unwrap(),
            n1.evaluate(0, Some(&m)).unwrap(),
        );
        assert_eq!(ec, en);
        // Out of range is named.
        let e = TrainConfig::resolve(
            TrainConfig::preset(Algo::R1es, "Pendulum-v1", 100, 0),
            None,
            &["reward_noise_std=-1".into()],
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("reward_noise_std"), "{e}");
    }
}

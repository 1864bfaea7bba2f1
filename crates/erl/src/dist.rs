//! A run's episodes played by several processes (the ranks of an MPI job),
//! with results that do not depend on how many there are.
//!
//! Rank 0 owns the run: the ES, SAC, the replay buffer and the run directory
//! ([`crate::Trainer`] with a [`Coordinator`]). The other ranks [`serve`]:
//! they play episodes that rank 0 hands out and send back their returns and,
//! for the hybrids, their transitions.
//!
//! - **Candidates are rebuilt, not sent.** Each serving rank keeps a replica
//!   of the ES, built from the run's config and rank 0's ES state when the run
//!   starts or resumes. A candidate is a function of the ES state, the seed, t
//!   and i, so a batch names candidate i of generation t, and rank 0 sends
//!   the returns of every `tell` (and the injected SAC actor's parameters,
//!   with `rl-to-es`) as soon as it has made it; each replica applies them
//!   in the same order and samples the next generation while rank 0 goes on. For
//!   R1-ES alone, only reset seeds and returns cross the wire. Any policy
//!   that is not a candidate (the injected SAC actor, the evaluated ES mean
//!   and SAC actor) is sent once per batch as its `f32` parameters.
//! - **Work is handed out as ranks become free**, not in fixed slices:
//!   episodes end at termination and have unequal lengths. Rank 0's own
//!   threads take episodes from the same counter, and each serving rank holds
//!   one episode per thread plus two in flight, which hides the time a
//!   request takes to be answered.
//! - **Results come back in job order.** An episode depends only on its
//!   policy and its reset seed, so the episodes, the buffer's contents, the
//!   ES updates and every file of the run are the same bytes for any number
//!   of ranks and threads (tested in `tests/dist.rs` through
//!   [`local_ranks`], and under `mpirun` by the CLI's tests).
//!
//! A rank that waits polls with short sleeps, so that it leaves the cores to
//! the threads at work (MPI's blocking calls spin).
//!
//! The [`Transport`] is all this module asks of MPI: point-to-point messages
//! of bytes. The binary's `mpi` feature implements it over rsmpi;
//! [`local_ranks`] over channels, for tests.

use std::collections::VecDeque;
use std::sync::{Mutex, mpsc};
use std::time::Duration;

use rpsa_agents::{ActorLayout, FlatPolicy, Scratch};
use rpsa_envs::Env;
use rpsa_envs::rollout::{Episode, OrderedJobs};
use rpsa_es::{DynStrategy, Injection};
use serde::{Deserialize, Serialize};

use crate::ErlError;
use crate::config::TrainConfig;
use crate::rollout::{Job, in_job_order, play_job, play_job_polling, run_episode};
use crate::workers::Workers;

/// Point-to-point messages of bytes between the ranks of a job.
pub trait Transport: Send {
    /// This process's rank, 0 ≤ rank < size.
    fn rank(&self) -> usize;
    /// Number of ranks.
    fn size(&self) -> usize;
    /// Sends `bytes` to rank `to` (messages from one rank to another arrive in order).
    fn send(&mut self, to: usize, bytes: &[u8]) -> Result<(), ErlError>;
    /// A message from any rank, if one has arrived: (source, bytes).
    fn try_recv(&mut self) -> Result<Option<(usize, Vec<u8>)>, ErlError>;
}

/// What rank 0 tells the ES replicas after a generation's `tell`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EsTell {
    /// The candidates' returns, in ask order.
    pub returns: Vec<f64>,
    /// The injected SAC actor's deterministic parameters and return (`rl-to-es`).
    pub injection: Option<(Vec<f64>, f64)>,
}

impl EsTell {
    /// Applies the tell to an ES replica exactly as the trainer applied it.
    fn apply(&self, es: &mut dyn DynStrategy) -> Result<(), ErlError> {
        match &self.injection {
            Some((x, fitness)) => {
                let inj = Injection {
                    x,
                    fitness: *fitness,
                };
                es.tell_with_injection(&self.returns, &[inj])?;
            }
            None => {
                es.tell(&self.returns)?;
            }
        }
        Ok(())
    }
}

#[derive(Debug, Serialize, Deserialize)]
enum WireJob {
    /// Candidate `index` of the generation the batch names.
    Candidate { index: u32, seed: u64 },
    /// The batch's policy `index`.
    Policy { index: u32, seed: u64 },
}

#[derive(Debug, Serialize, Deserialize)]
struct Batch {
    id: u64,
    /// The ES generation the candidate jobs belong to.
    generation: Option<u64>,
    /// Deterministic parameters of the non-candidate policies.
    policies: Vec<Vec<f32>>,
    jobs: Vec<WireJob>,
    record: bool,
}

#[derive(Debug, Serialize, Deserialize)]
enum Msg {
    /// Rank 0 → all, once: the run's config (TOML) and ES state (JSON).
    Init {
        config: String,
        es_state: Option<String>,
    },
    /// Rank 0 → all, right after each `tell`: the replicas update (and
    /// sample the next generation) while rank 0 goes on.
    Tell(EsTell),
    /// Rank 0 → all: the episodes of one call.
    Batch(Batch),
    /// Serving rank → 0: ready for `slots` jobs of the batch.
    Ready { batch: u64, slots: u32 },
    /// Rank 0 → serving rank: play job `job`.
    Assign { batch: u64, job: u32 },
    /// Serving rank → 0: job `job`'s episode (or its error).
    Done {
        batch: u64,
        job: u32,
        episode: Result<Episode, String>,
    },
    /// Rank 0 → serving rank: no more jobs of this batch for you.
    BatchDone { batch: u64 },
    /// Rank 0 → all: the run is over.
    Shutdown,
}

fn encode(m: &Msg) -> Result<Vec<u8>, ErlError> {
    bincode::serialize(m).map_err(|e| ErlError::Dist(format!("cannot encode a message: {e}")))
}

fn decode(from: usize, bytes: &[u8]) -> Result<Msg, ErlError> {
    bincode::deserialize(bytes).map_err(|e| {
        ErlError::Dist(format!(
            "unreadable message of {} bytes from rank {from}: {e} (are all ranks the same rpsa build?)",
            bytes.len()
        ))
    })
}

/// Waits for the next message, sleeping between polls (up to `max_wait`).
fn recv(t: &mut dyn Transport, max_wait: Duration) -> Result<(usize, Msg), ErlError> {
    let mut wait = Duration::from_micros(2);
    loop {
        if let Some((from, bytes)) = t.try_recv()? {
            return Ok((from, decode(from, &bytes)?));
        }
        std::thread::sleep(wait);
        wait = (wait * 2).min(max_wait);
    }
}

/// How long rank 0's dispatcher sleeps at most between polls.
const DISPATCH_WAIT: Duration = Duration::from_micros(100);
/// How many steps of its own episode rank 0's main thread plays between two
/// looks at the serving ranks' messages (an MPI probe costs about a
/// microsecond, a MuJoCo step tens).
const POLL_EVERY_STEPS: usize = 16;
/// How long a serving rank sleeps at most between polls.
const SERVE_WAIT: Duration = Duration::from_millis(1);

/// Jobs each serving rank holds during a batch, and how many ranks have not
/// been told the batch is done.
struct Outstanding {
    jobs: Vec<usize>,
    open: usize,
}

/// Rank 0's side: hands a call's episodes to its own threads and to the
/// serving ranks, and keeps their ES replicas in step.
pub struct Coordinator {
    t: Box<dyn Transport>,
    next_batch: u64,
    bytes_sent: u64,
    bytes_received: u64,
    remote_episodes: u64,
    shut: bool,
}

/// What a distributed run has sent and received so far (all of it through rank 0).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct DistStats {
    pub ranks: usize,
    pub bytes_sent: u64,
    pub bytes_received: u64,
    /// Episodes played by the other ranks.
    pub remote_episodes: u64,
}

impl Coordinator {
    /// Starts the serving ranks on a run: sends them its config (TOML) and
    /// its ES state (JSON), as they stand now.
    pub fn start(
        t: Box<dyn Transport>,
        config: String,
        es_state: Option<String>,
    ) -> Result<Self, ErlError> {
        if t.rank() != 0 {
            return Err(ErlError::Dist(format!(
                "the coordinator runs on rank 0, not rank {}",
                t.rank()
            )));
        }
        let mut c = Self {
            t,
            next_batch: 0,
            bytes_sent: 0,
            bytes_received: 0,
            remote_episodes: 0,
            shut: false,
        };
        c.send_all(&Msg::Init { config, es_state })?;
        Ok(c)
    }

    /// Number of ranks.
    pub fn size(&self) -> usize {
        self.t.size()
    }

    /// Traffic and remote work so far.
    pub fn stats(&self) -> DistStats {
        DistStats {
            ranks: self.t.size(),
            bytes_sent: self.bytes_sent,
            bytes_received: self.bytes_received,
            remote_episodes: self.remote_episodes,
        }
    }

    /// Sends a `tell` to the replicas at once, so that they update and
    /// sample the next generation while rank 0 does the rest of its own.
    pub fn es_told(&mut self, tell: EsTell) -> Result<(), ErlError> {
        self.send_all(&Msg::Tell(tell))
    }

    /// Rank 0's main thread during a batch: plays episodes on `env` like
    /// the other threads, and between two of them answers the serving ranks
    /// (no thread of its own polls while there is work), until each has been
    /// told the batch is done.
    fn dispatch(
        &mut self,
        id: u64,
        jobs: &[Job<'_>],
        record: bool,
        env: &mut dyn Env,
        queue: &OrderedJobs<Result<Episode, ErlError>>,
    ) -> Result<(), ErlError> {
        let size = self.t.size();
        let mut ranks = Outstanding {
            jobs: vec![0usize; size],
            open: size - 1,
        };
        let mut wait = Duration::from_micros(2);
        loop {
            let answered = self.answer_ranks(id, jobs.len(), queue, &mut ranks)?;
            // Then play one episode, if any is left, answering the ranks
            // every few steps of it.
            if let Some(i) = queue.take() {
                let mut failed = None;
                let mut between = || {
                    self.answer_ranks(id, jobs.len(), queue, &mut ranks)
                        .map(|_| ())
                        .map_err(|e| {
                            let said = ErlError::Dist(e.to_string());
                            failed = Some(e);
                            said
                        })
                };
                let ep = play_job_polling(env, &jobs[i], record, POLL_EVERY_STEPS, &mut between);
                if let Some(e) = failed {
                    return Err(e);
                }
                queue.put(i, ep);
                wait = Duration::from_micros(2);
                continue;
            }
            if ranks.open == 0 {
                return Ok(());
            }
            if answered {
                wait = Duration::from_micros(2);
            } else {
                std::thread::sleep(wait);
                wait = (wait * 2).min(DISPATCH_WAIT);
            }
        }
    }

    /// Answers every message that has arrived from the serving ranks during
    /// batch `id` (of `n` jobs): takes the episodes they played, hands each
    /// as many jobs as it asks for, and tells it the batch is done once no
    /// job is left and it holds none. Whether anything had arrived.
    fn answer_ranks(
        &mut self,
        id: u64,
        n: usize,
        queue: &OrderedJobs<Result<Episode, ErlError>>,
        ranks: &mut Outstanding,
    ) -> Result<bool, ErlError> {
        let mut answered = false;
        while let Some((from, bytes)) = self.t.try_recv()? {
            answered = true;
            self.bytes_received += bytes.len() as u64;
            let slots = match decode(from, &bytes)? {
                Msg::Ready { batch, slots } if batch == id => slots.max(1) as usize,
                Msg::Done {
                    batch,
                    job,
                    episode,
                } if batch == id && (job as usize) < n => {
                    ranks.jobs[from] = ranks.jobs[from].saturating_sub(1);
                    self.remote_episodes += 1;
                    queue.put(
                        job as usize,
                        episode.map_err(|e| ErlError::Dist(format!("rank {from}: {e}"))),
                    );
                    1
                }
                other => {
                    return Err(ErlError::Dist(format!(
                        "rank {from} sent {} during batch {id}",
                        msg_name(&other)
                    )));
                }
            };
            for _ in 0..slots {
                if let Some(j) = queue.take() {
                    self.send(
                        from,
                        &Msg::Assign {
                            batch: id,
                            job: j as u32,
                        },
                    )?;
                    ranks.jobs[from] += 1;
                } else {
                    if ranks.jobs[from] == 0 {
                        self.send(from, &Msg::BatchDone { batch: id })?;
                        ranks.open -= 1;
                    }
                    break;
                }
            }
        }
        Ok(answered)
    }

    /// Sends `m` to every other rank, counting the bytes.
    fn send_all(&mut self, m: &Msg) -> Result<(), ErlError> {
        let bytes = encode(m)?;
        for r in 1..self.t.size() {
            self.t.send(r, &bytes)?;
            self.bytes_sent += bytes.len() as u64;
        }
        Ok(())
    }

    fn send(&mut self, to: usize, m: &Msg) -> Result<(), ErlError> {
        let bytes = encode(m)?;
        self.bytes_sent += bytes.len() as u64;
        self.t.send(to, &bytes)
    }

    /// Tells the serving ranks the run is over (also done on drop).
    pub fn shutdown(&mut self) {
        if self.shut {
            return;
        }
        self.shut = true;
        cancel(self.t.as_mut());
    }
}

impl Drop for Coordinator {
    fn drop(&mut self) {
        self.shutdown();
    }
}

fn msg_name(m: &Msg) -> &'static str {
    match m {
        Msg::Init { .. } => "Init",
        Msg::Tell(_) => "Tell",
        Msg::Batch(_) => "Batch",
        Msg::Ready { .. } => "Ready",
        Msg::Assign { .. } => "Assign",
        Msg::Done { .. } => "Done",
        Msg::BatchDone { .. } => "BatchDone",
        Msg::Shutdown => "Shutdown",
    }
}

fn play(
    env: &mut dyn Env,
    policy: &FlatPolicy,
    seed: u64,
    record: bool,
    scratch: &mut Scratch,
) -> Result<Episode, ErlError> {
    let mut act = |obs: &[f64], out: &mut [f64]| -> Result<(), ErlError> {
        policy.act_with(obs, out, scratch)?;
        Ok(())
    };
    run_episode(env, seed, record, &mut act)
}

/// Rank 0's side as the trainer's workers: this rank's threads and the
/// serving ranks take the jobs of one [`OrderedJobs`].
impl Workers for Coordinator {
    /// Plays `jobs` on this rank's `envs` and on the serving ranks; returns
    /// the episodes in job order. Jobs with a `candidate` index belong to ES
    /// generation `generation`.
    fn play(
        &mut self,
        envs: &mut [Box<dyn Env>],
        jobs: &[Job<'_>],
        record: bool,
        generation: Option<u64>,
    ) -> Result<Vec<Episode>, ErlError> {
        if jobs.is_empty() {
            return Ok(Vec::new());
        }
        if envs.is_empty() {
            return Err(ErlError::Data("no environments on rank 0".into()));
        }
        let id = self.next_batch;
        self.next_batch += 1;
        let mut policies: Vec<Vec<f32>> = Vec::new();
        let mut seen: Vec<*const FlatPolicy> = Vec::new();
        let wire: Vec<WireJob> = jobs
            .iter()
            .map(|j| match j.candidate {
                Some(i) => WireJob::Candidate {
                    index: i as u32,
                    seed: j.seed,
                },
                None => {
                    let p = j.policy as *const FlatPolicy;
                    let index = seen.iter().position(|&q| q == p).unwrap_or_else(|| {
                        seen.push(p);
                        policies.push(j.policy.params().to_vec());
                        seen.len() - 1
                    });
                    WireJob::Policy {
                        index: index as u32,
                        seed: j.seed,
                    }
                }
            })
            .collect();
        self.send_all(&Msg::Batch(Batch {
            id,
            generation,
            policies,
            jobs: wire,
            record,
        }))?;
        // This rank's threads take jobs from the queue the serving ranks are
        // assigned from; the main thread also answers the ranks (dispatch).
        let queue = OrderedJobs::new(jobs.len());
        let workers = envs.len().min(jobs.len());
        let run = |env: &mut Box<dyn Env>, i: usize| play_job(env.as_mut(), &jobs[i], record);
        let dispatched = queue.run_on(
            &mut envs[..workers],
            |env| self.dispatch(id, jobs, record, env.as_mut(), &queue),
            run,
            |_| false,
        );
        dispatched?;
        in_job_order(queue.into_slots())
    }

    fn keeps_es_replicas(&self) -> bool {
        true
    }

    fn es_told(&mut self, tell: EsTell) -> Result<(), ErlError> {
        Coordinator::es_told(self, tell)
    }

    fn stats(&self) -> Option<DistStats> {
        Some(Coordinator::stats(self))
    }
}

/// Tells serving ranks that no run is coming (rank 0 failed before it could
/// start one), so that they exit instead of waiting.
pub fn cancel(t: &mut dyn Transport) {
    if let Ok(bytes) = encode(&Msg::Shutdown) {
        for r in 1..t.size() {
            let _ = t.send(r, &bytes);
        }
    }
}

/// What a serving rank keeps between batches.
struct Server {
    envs: Vec<Box<dyn Env>>,
    layout: ActorLayout,
    es: Option<Box<dyn DynStrategy>>,
}

/// A serving rank (rank ≥ 1): waits for rank 0's run, then plays the
/// episodes it is handed until rank 0 shuts the run down.
pub fn serve(t: &mut dyn Transport) -> Result<(), ErlError> {
    let (from, first) = recv(t, SERVE_WAIT)?;
    let (config, es_state) = match first {
        Msg::Init { config, es_state } => (config, es_state),
        Msg::Shutdown => return Ok(()),
        other => {
            return Err(ErlError::Dist(format!(
                "rank {from} sent {} before the run's Init",
                msg_name(&other)
            )));
        }
    };
    let mut server = Server::new(&config, es_state.as_deref())?;
    loop {
        match recv(t, SERVE_WAIT)? {
            (_, Msg::Shutdown) => return Ok(()),
            (_, Msg::Tell(tell)) => server.tell(&tell)?,
            (_, Msg::Batch(b)) => server.batch(t, b)?,
            (from, other) => {
                return Err(ErlError::Dist(format!(
                    "rank {from} sent {} between batches",
                    msg_name(&other)
                )));
            }
        }
    }
}

impl Server {
    fn new(config: &str, es_state: Option<&str>) -> Result<Self, ErlError> {
        let cfg = TrainConfig::from_toml(config)?;
        let (envs, layout) = crate::factory::rollout_envs_and_layout(&cfg)?;
        let es = match es_state {
            Some(s) => {
                // m0 only sets the dimension: the state replaces it.
                let mut es = crate::factory::build_es(&cfg, vec![0.0; layout.deterministic_dim()])?;
                es.set_state_bytes(s.as_bytes())
                    .map_err(|e| ErlError::Dist(format!("ES state from rank 0: {e}")))?;
                es.ask(); // ahead of the first batch
                Some(es)
            }
            None => None,
        };
        Ok(Self { envs, layout, es })
    }

    /// Applies rank 0's `tell` and samples the next generation ahead of its batch.
    fn tell(&mut self, tell: &EsTell) -> Result<(), ErlError> {
        let es = self
            .es
            .as_mut()
            .ok_or_else(|| ErlError::Dist("rank 0 told an ES this rank does not have".into()))?;
        tell.apply(es)?;
        es.ask();
        Ok(())
    }

    fn batch(&mut self, t: &mut dyn Transport, b: Batch) -> Result<(), ErlError> {
        let mut policies = Vec::with_capacity(b.policies.len());
        for p in &b.policies {
            policies.push(FlatPolicy::new(self.layout.clone(), p)?);
        }
        let mut candidates: Vec<Option<FlatPolicy>> = Vec::new();
        if let Some(g) = b.generation {
            let es = self.es.as_mut().ok_or_else(|| {
                ErlError::Dist("a batch of candidates, but this rank has no ES".into())
            })?;
            if es.generation() != g {
                return Err(ErlError::Dist(format!(
                    "ES replica at generation {}, rank 0 at {g}: out of step",
                    es.generation()
                )));
            }
            let pop = es.ask();
            candidates = (0..pop.len()).map(|_| None).collect();
            for j in &b.jobs {
                if let WireJob::Candidate { index, .. } = j {
                    let i = *index as usize;
                    if i >= pop.len() {
                        return Err(ErlError::Dist(format!(
                            "candidate {i} of a population of {}",
                            pop.len()
                        )));
                    }
                    if candidates[i].is_none() {
                        candidates[i] =
                            Some(FlatPolicy::from_f64(self.layout.clone(), pop.get(i))?);
                    }
                }
            }
        }
        let lookup = |job: u32| -> Result<(&FlatPolicy, u64), String> {
            match b.jobs.get(job as usize) {
                Some(WireJob::Candidate { index, seed }) => candidates
                    .get(*index as usize)
                    .and_then(|c| c.as_ref())
                    .map(|p| (p, *seed))
                    .ok_or_else(|| format!("no candidate {index}")),
                Some(WireJob::Policy { index, seed }) => policies
                    .get(*index as usize)
                    .map(|p| (p, *seed))
                    .ok_or_else(|| format!("no policy {index}")),
                None => Err(format!("no job {job}")),
            }
        };
        let threads = self.envs.len();
        t.send(
            0,
            &encode(&Msg::Ready {
                batch: b.id,
                slots: threads as u32 + 1,
            })?,
        )?;
        // Jobs assigned and not yet started (and whether the batch is over);
        // episodes the helper threads played, to send back.
        let queue: Mutex<(VecDeque<u32>, bool)> = Mutex::new((VecDeque::new(), false));
        let wake = std::sync::Condvar::new();
        let (done_tx, done_rx) = mpsc::channel::<(u32, Result<Episode, String>)>();
        let record = b.record;
        let (mine, others) = self.envs.split_at_mut(1);
        std::thread::scope(|s| -> Result<(), ErlError> {
            for env in others.iter_mut() {
                let (queue, wake, done_tx, lookup) = (&queue, &wake, done_tx.clone(), &lookup);
                s.spawn(move || {
                    let mut scratch: Option<Scratch> = None;
                    loop {
                        let job = {
                            let mut q = queue.lock().expect("no poisoned queue");
                            loop {
                                if let Some(j) = q.0.pop_front() {
                                    break Some(j);
                                }
                                if q.1 {
                                    break None;
                                }
                                q = wake.wait(q).expect("no poisoned queue");
                            }
                        };
                        let Some(job) = job else { return };
                        let r = play_assigned(env.as_mut(), lookup, job, record, &mut scratch);
                        if done_tx.send((job, r)).is_err() {
                            return;
                        }
                    }
                });
            }
            drop(done_tx);
            let mut scratch = None;
            let mut play_here =
                |job: u32| play_assigned(mine[0].as_mut(), &lookup, job, record, &mut scratch);
            let out = answer(t, b.id, &queue, &wake, &done_rx, &mut play_here);
            // Whatever happened, let the threads finish.
            queue.lock().expect("no poisoned queue").1 = true;
            wake.notify_all();
            out
        })
    }
}

/// Plays job `job` of a batch on `env`, its policy and seed from `lookup`.
fn play_assigned<'a>(
    env: &mut dyn Env,
    lookup: &(dyn Fn(u32) -> Result<(&'a FlatPolicy, u64), String> + Sync),
    job: u32,
    record: bool,
    scratch: &mut Option<Scratch>,
) -> Result<Episode, String> {
    lookup(job).and_then(|(p, seed)| {
        let sc = scratch.get_or_insert_with(|| Scratch::new(p.layout()));
        play(env, p, seed, record, sc).map_err(|e| e.to_string())
    })
}

/// The serving rank's main thread during a batch: queues the jobs rank 0
/// assigns, sends back the episodes played, and plays queued jobs itself
/// (`play_here`) between two looks at its messages, until rank 0 says the
/// batch is done and nothing is left in flight.
fn answer(
    t: &mut dyn Transport,
    id: u64,
    queue: &Mutex<(VecDeque<u32>, bool)>,
    wake: &std::sync::Condvar,
    done_rx: &mpsc::Receiver<(u32, Result<Episode, String>)>,
    play_here: &mut dyn FnMut(u32) -> Result<Episode, String>,
) -> Result<(), ErlError> {
    let mut in_flight = 0usize;
    let mut batch_done = false;
    let mut wait = Duration::from_micros(2);
    let done = |t: &mut dyn Transport, job: u32, episode| -> Result<(), ErlError> {
        t.send(
            0,
            &encode(&Msg::Done {
                batch: id,
                job,
                episode,
            })?,
        )
    };
    loop {
        let mut busy = false;
        while let Ok((job, episode)) = done_rx.try_recv() {
            busy = true;
            in_flight -= 1;
            done(t, job, episode)?;
        }
        while let Some((from, bytes)) = t.try_recv()? {
            busy = true;
            match decode(from, &bytes)? {
                Msg::Assign { batch, job } if batch == id => {
                    in_flight += 1;
                    queue.lock().expect("no poisoned queue").0.push_back(job);
                    wake.notify_one();
                }
                Msg::BatchDone { batch } if batch == id => {
                    // What follows belongs to the next batch.
                    batch_done = true;
                    break;
                }
                other => {
                    return Err(ErlError::Dist(format!(
                        "rank {from} sent {} during batch {id}",
                        msg_name(&other)
                    )));
                }
            }
        }
        if batch_done && in_flight == 0 {
            return Ok(());
        }
        let mine = queue.lock().expect("no poisoned queue").0.pop_front();
        if let Some(job) = mine {
            let episode = play_here(job);
            in_flight -= 1;
            done(t, job, episode)?;
            continue;
        }
        if busy {
            wait = Duration::from_micros(2);
        } else {
            std::thread::sleep(wait);
            wait = (wait * 2).min(DISPATCH_WAIT);
        }
    }
}

/// `n` ranks in one process, joined by channels: a [`Transport`] for tests
/// and for checking layout independence without MPI.
pub fn local_ranks(n: usize) -> Vec<Box<dyn Transport>> {
    let (txs, rxs): (Vec<_>, Vec<_>) = (0..n).map(|_| mpsc::channel::<(usize, Vec<u8>)>()).unzip();
    rxs.into_iter()
        .enumerate()
        .map(|(rank, rx)| {
            Box::new(LocalRank {
                rank,
                peers: txs.clone(),
                rx,
            }) as Box<dyn Transport>
        })
        .collect()
}

struct LocalRank {
    rank: usize,
    peers: Vec<mpsc::Sender<(usize, Vec<u8>)>>,
    rx: mpsc::Receiver<(usize, Vec<u8>)>,
}

impl Transport for LocalRank {
    fn rank(&self) -> usize {
        self.rank
    }

    fn size(&self) -> usize {
        self.peers.len()
    }

    fn send(&mut self, to: usize, bytes: &[u8]) -> Result<(), ErlError> {
        self.peers
            .get(to)
            .ok_or_else(|| ErlError::Dist(format!("no rank {to}")))?
            .send((self.rank, bytes.to_vec()))
            .map_err(|_| ErlError::Dist(format!("rank {to} has exited")))
    }

    fn try_recv(&mut self) -> Result<Option<(usize, Vec<u8>)>, ErlError> {
        match self.rx.try_recv() {
            Ok(m) => Ok(Some(m)),
            Err(mpsc::TryRecvError::Empty) => Ok(None),
            Err(mpsc::TryRecvError::Disconnected) => Ok(None),
        }
    }
}

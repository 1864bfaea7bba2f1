//! Runs across ranks (`rpsa_erl::dist`, here over in-process channels; the
//! CLI's tests do the same under `mpirun`): the run directory's metrics and
//! evaluations are the same bytes for 1, 2 and 3 ranks, for every algorithm
//! and with any thread count, and a run started across ranks resumes in one
//! process (and the other way round) bit-exactly.

use std::path::Path;

use rpsa_erl::dist::{DistStats, Transport, local_ranks, serve};
use rpsa_erl::{Algo, RunEnd, TrainConfig, Trainer};

fn small(algo: Algo, steps: u64, threads: usize, extra: &[&str]) -> TrainConfig {
    let sets: Vec<String> = [
        "sac.hidden=[16, 16]",
        "sac.batch_size=32",
        "sac.learning_starts=200",
        "sac.buffer_size=5000",
        "eval.every_steps=1000",
        "eval.episodes=3",
        "eval.select_episodes=2",
        "checkpoint_every_steps=1000",
        "es.r1es.lambda=5",
    ]
    .iter()
    .chain(extra)
    .map(|s| s.to_string())
    .chain([format!("threads={threads}"), "grad_threads=1".to_string()])
    .collect();
    let mut c = TrainConfig::resolve(
        TrainConfig::preset(algo, "Pendulum-v1", steps, 11),
        None,
        &sets,
    )
    .unwrap();
    // TD3's networks and collection as small as SAC's.
    if let Some(t) = c.td3.as_mut() {
        (t.hidden, t.batch_size, t.buffer_size) = (vec![16, 16], 32, 5000);
        c.learner.learning_starts = 200;
    }
    c
}

/// Rank 0's transport, except that its first poll waits for a message:
/// the first batch's first job then goes to the serving rank that asked for
/// work first, so with one thread on rank 0 (nothing else there to take the
/// job) the other ranks play at least one episode however the scheduler runs
/// the threads. Every later poll is the plain one.
struct FirstBatchWaits {
    inner: Box<dyn Transport>,
    waited: bool,
}

impl Transport for FirstBatchWaits {
    fn rank(&self) -> usize {
        self.inner.rank()
    }
    fn size(&self) -> usize {
        self.inner.size()
    }
    fn send(&mut self, to: usize, bytes: &[u8]) -> Result<(), rpsa_erl::ErlError> {
        self.inner.send(to, bytes)
    }
    fn try_recv(&mut self) -> Result<Option<(usize, Vec<u8>)>, rpsa_erl::ErlError> {
        if std::mem::replace(&mut self.waited, true) {
            return self.inner.try_recv();
        }
        let give_up = std::time::Instant::now() + std::time::Duration::from_secs(120);
        while std::time::Instant::now() < give_up {
            if let Some(m) = self.inner.try_recv()? {
                return Ok(Some(m));
            }
            std::thread::sleep(std::time::Duration::from_micros(200));
        }
        Ok(None)
    }
}

fn files(dir: &Path) -> (String, String) {
    let read = |n: &str| std::fs::read_to_string(dir.join(n)).unwrap();
    (read("metrics.jsonl"), read("eval.jsonl"))
}

/// Runs `t` with `ranks` ranks (rank 0 in this thread, the others on threads
/// of their own), to its end or its pause point.
fn run_ranked(t: Trainer, ranks: usize) -> RunEnd {
    run_ranked_stats(t, ranks).0
}

fn run_ranked_stats(mut t: Trainer, ranks: usize) -> (RunEnd, Option<DistStats>) {
    if ranks == 1 {
        return (t.run(|_| {}).unwrap(), None);
    }
    let mut all = local_ranks(ranks);
    let servers: Vec<Box<dyn Transport>> = all.drain(1..).collect();
    let rank0: Box<dyn Transport> = Box::new(FirstBatchWaits {
        inner: all.pop().unwrap(),
        waited: false,
    });
    std::thread::scope(|s| {
        let handles: Vec<_> = servers
            .into_iter()
            .map(|mut tr| {
                s.spawn(move || {
                    let r = serve(tr.as_mut());
                    if let Err(e) = &r {
                        // Rank 0 would wait for this rank for ever: say why, and stop.
                        eprintln!("serving rank failed: {e}");
                        std::process::exit(101);
                    }
                    r
                })
            })
            .collect();
        t.distribute(rank0).unwrap();
        let end = t.run(|_| {}).unwrap();
        let stats = t.dist_stats().unwrap();
        assert_eq!(stats.ranks, ranks);
        drop(t); // shuts the servers down
        for h in handles {
            h.join().unwrap().unwrap();
        }
        (end, Some(stats))
    })
}

#[test]
fn the_files_do_not_depend_on_the_number_of_ranks() {
    for algo in [
        Algo::R1es,
        Algo::RpsaRl,
        Algo::R1esRl,
        Algo::Sac,
        Algo::RpsaTd3,
    ] {
        let mut reference: Option<(String, String)> = None;
        for (ranks, threads) in [(1, 1), (2, 1), (3, 2)] {
            let tmp = tempfile::tempdir().unwrap();
            let t = Trainer::create(small(algo, 2500, threads, &[]), tmp.path()).unwrap();
            let (end, stats) = run_ranked_stats(t, ranks);
            assert_eq!(end, RunEnd::Finished);
            // SAC alone has only its evaluations to hand out; with two
            // threads on rank 0 its own helper may take every job.
            if let Some(s) = stats.filter(|_| algo.uses_es() && threads == 1) {
                assert!(
                    s.remote_episodes > 0,
                    "{algo:?}: the other ranks played nothing: {s:?}"
                );
            }
            let got = files(tmp.path());
            assert!(got.1.lines().count() >= 3, "{algo:?}: {}", got.1);
            match &reference {
                None => reference = Some(got),
                Some(r) => {
                    assert!(
                        r.0 == got.0,
                        "{algo:?}: metrics.jsonl differs with {ranks} ranks"
                    );
                    assert!(
                        r.1 == got.1,
                        "{algo:?}: eval.jsonl differs with {ranks} ranks"
                    );
                }
            }
        }
    }
}

#[test]
fn an_exact_budget_cuts_the_same_episodes_on_any_number_of_ranks() {
    // 2537 cuts r1es's candidates (1000 steps a generation) and rpsa-rl's.
    for algo in [Algo::R1es, Algo::RpsaRl] {
        let mut reference: Option<(String, String)> = None;
        for (ranks, threads) in [(1, 1), (3, 2)] {
            let tmp = tempfile::tempdir().unwrap();
            let cfg = small(algo, 2537, threads, &["budget=\"exact\""]);
            let t = Trainer::create(cfg, tmp.path()).unwrap();
            assert_eq!(run_ranked(t, ranks), RunEnd::Finished);
            let got = files(tmp.path());
            let last: serde_json::Value =
                serde_json::from_str(got.0.lines().last().unwrap()).unwrap();
            assert_eq!(last["step"], 2537.0, "{algo:?}, {ranks} ranks");
            match &reference {
                None => reference = Some(got),
                Some(r) => assert!(*r == got, "{algo:?}: files differ with {ranks} ranks"),
            }
        }
    }
}

#[test]
fn the_sac_actor_injected_into_the_es_is_sent_and_matches() {
    // rl-to-es: the replicas must apply the injected actor exactly as rank 0.
    let extra = ["hybrid.injection=\"rl-to-es\""];
    let mut reference = None;
    for ranks in [1, 3] {
        let tmp = tempfile::tempdir().unwrap();
        let t = Trainer::create(small(Algo::RpsaRl, 2500, 1, &extra), tmp.path()).unwrap();
        run_ranked(t, ranks);
        let got = files(tmp.path());
        assert!(
            got.0.contains("charts/injected_return"),
            "no injection happened"
        );
        match &reference {
            None => reference = Some(got),
            Some(r) => assert!(r == &got, "rl-to-es run differs with {ranks} ranks"),
        }
    }
}

#[test]
fn a_run_resumes_across_layouts() {
    for algo in [Algo::R1es, Algo::RpsaRl] {
        let whole = tempfile::tempdir().unwrap();
        run_ranked(
            Trainer::create(small(algo, 3000, 1, &[]), whole.path()).unwrap(),
            1,
        );
        // 3 ranks, then 1 process; 1 process, then 2 ranks.
        for (first, second) in [(3, 1), (1, 2)] {
            let tmp = tempfile::tempdir().unwrap();
            let mut t = Trainer::create(small(algo, 3000, 1, &[]), tmp.path()).unwrap();
            t.stop_after_checkpoint_at = Some(1500);
            assert_eq!(run_ranked(t, first), RunEnd::Paused);
            let t = Trainer::resume(tmp.path()).unwrap();
            assert!(t.total_steps() < 3000);
            assert_eq!(run_ranked(t, second), RunEnd::Finished);
            assert!(
                files(tmp.path()) == files(whole.path()),
                "{algo:?}: {first} ranks then {second} differs from one uninterrupted run"
            );
        }
    }
}

#[test]
fn a_server_without_a_run_exits_on_cancel() {
    let mut all = local_ranks(2);
    let mut server = all.pop().unwrap();
    let mut rank0 = all.pop().unwrap();
    rpsa_erl::dist::cancel(rank0.as_mut());
    serve(server.as_mut()).unwrap();
}

#[test]
fn any_registered_strategy_runs_the_same_across_ranks() {
    // The replicas build the ES through the registry from the run's config:
    // sep-CMA-ES and LM-MA-ES under RPSA, in the hybrid, give the same bytes
    // on 1 and 3 ranks.
    for kind in ["sepcmaes", "lmmaes"] {
        let extra = [
            format!("es.kind={kind}"),
            format!("es.{kind}={{lambda = 6}}"),
        ];
        let extra: Vec<&str> = extra.iter().map(String::as_str).collect();
        let mut reference = None;
        for ranks in [1, 3] {
            let tmp = tempfile::tempdir().unwrap();
            let t = Trainer::create(small(Algo::RpsaRl, 2500, 1, &extra), tmp.path()).unwrap();
            run_ranked(t, ranks);
            let got = files(tmp.path());
            assert!(got.0.contains("es/rpsa_r"), "{}", got.0);
            match &reference {
                None => reference = Some(got),
                Some(r) => assert!(r == &got, "{kind} run differs with {ranks} ranks"),
            }
        }
    }
}

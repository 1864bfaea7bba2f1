//! SAC integration tests: determinism, checkpoint resume, NaN robustness,
//! flat-vector round trips. The learning test runs the trainer's SAC loop
//! (crates/erl/tests/learning.rs).

use rpsa_agents::{FlatPolicy, ReplayBuffer, RlError, Sac, SacConfig, SacEngine};
use rpsa_core::{Rng, derive_rng};
use rpsa_envs::{Env, Kwargs};

fn pendulum() -> Box<dyn Env> {
    rpsa_envs::make("Pendulum-v1", &Kwargs::default(), None).unwrap()
}

fn small() -> SacConfig {
    SacConfig {
        hidden: vec![32, 32],
        batch_size: 32,
        ..SacConfig::sb3()
    }
}

/// The engines of this build: burn only with the cargo feature `burn`.
fn engines() -> Vec<SacEngine> {
    SacEngine::built()
}

fn small_on(engine: SacEngine) -> SacConfig {
    SacConfig { engine, ..small() }
}

/// A buffer of random Pendulum transitions.
fn filled_buffer(n: usize, seed: u64) -> ReplayBuffer {
    let mut env = pendulum();
    let mut rng = derive_rng(seed, &[99]);
    let mut buf = ReplayBuffer::new(10_000, 3, 1).unwrap();
    let mut obs = env.reset_with(&mut rng);
    for t in 0..n {
        let a = [((t * 7919) % 400) as f64 / 100.0 - 2.0];
        let s = env.step(&a).unwrap();
        buf.push(&obs, &a, s.reward, &s.obs, s.terminated).unwrap();
        obs = if s.truncated || s.terminated {
            env.reset_with(&mut rng)
        } else {
            s.obs
        };
    }
    buf
}

fn losses(sac: &mut Sac, buf: &ReplayBuffer, rng: &mut Rng, n: usize) -> Vec<[u64; 3]> {
    (0..n)
        .map(|_| {
            let m = sac.update(buf, rng).unwrap();
            ["losses/critic", "losses/actor", "losses/alpha"].map(|k| m.get(k).unwrap().to_bits())
        })
        .collect()
}

#[test]
fn same_seed_same_losses_bitwise() {
    for engine in engines() {
        same_seed_same_losses(engine);
    }
}

fn same_seed_same_losses(engine: SacEngine) {
    let buf = filled_buffer(600, 0);
    let run = || {
        let mut sac = Sac::new(small_on(engine), 3, &[-2.0], &[2.0], 7).unwrap();
        let mut rng = derive_rng(7, &[4]);
        losses(&mut sac, &buf, &mut rng, 1000)
    };
    let (a, b) = (run(), run());
    assert_eq!(a.len(), 1000);
    assert!(
        a == b,
        "first differing update: {:?}",
        a.iter().zip(&b).position(|(x, y)| x != y)
    );
    // And a different seed differs.
    let mut sac = Sac::new(small_on(engine), 3, &[-2.0], &[2.0], 8).unwrap();
    let c = losses(&mut sac, &buf, &mut derive_rng(7, &[4]), 3);
    assert_ne!(a[..3], c[..]);
}

/// burn-flex splits the large matmuls (256-256 layers at batch 256) over
/// rayon's threads, the fused engine runs the twin critics on two: the
/// losses must not depend on how many there are.
#[test]
fn losses_do_not_depend_on_rayon_threads() {
    for engine in engines() {
        losses_do_not_depend_on_threads(engine);
    }
}

fn losses_do_not_depend_on_threads(engine: SacEngine) {
    let buf = filled_buffer(600, 1);
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            let cfg = SacConfig {
                hidden: vec![256, 256],
                batch_size: 256,
                engine,
                ..SacConfig::sb3()
            };
            let mut sac = Sac::new(cfg, 3, &[-2.0], &[2.0], 3).unwrap();
            let mut rng = derive_rng(3, &[4]);
            losses(&mut sac, &buf, &mut rng, 20)
        })
    };
    let (one, two) = (run(1), run(2));
    assert!(
        one == two,
        "1 vs 2 threads: first differing update: {:?}",
        one.iter().zip(&two).position(|(x, y)| x != y)
    );
}

#[test]
fn checkpoint_resume_is_bit_exact() {
    for engine in engines() {
        checkpoint_resume(engine);
    }
}

fn checkpoint_resume(engine: SacEngine) {
    let buf = filled_buffer(400, 1);
    let (n, m) = (30, 20);
    let mut whole = Sac::new(small_on(engine), 3, &[-2.0], &[2.0], 3).unwrap();
    let mut rng = derive_rng(3, &[4]);
    let all = losses(&mut whole, &buf, &mut rng, n + m);

    let mut first = Sac::new(small_on(engine), 3, &[-2.0], &[2.0], 3).unwrap();
    let mut rng = derive_rng(3, &[4]);
    let head = losses(&mut first, &buf, &mut rng, n);
    let bytes = first.save_state().unwrap();
    let rng_json = serde_json::to_string(&rng).unwrap();
    drop(first);
    let buf2 = ReplayBuffer::from_bytes(&buf.to_bytes()).unwrap();
    let mut resumed = Sac::load_state(&bytes).unwrap();
    let mut rng: Rng = serde_json::from_str(&rng_json).unwrap();
    let tail = losses(&mut resumed, &buf2, &mut rng, m);
    assert_eq!(&all[..n], &head[..]);
    assert_eq!(&all[n..], &tail[..]);
    assert_eq!(whole.save_state().unwrap(), resumed.save_state().unwrap());

    // Corrupt checkpoints are errors, not panics.
    for cut in [0, 10, bytes.len() / 2, bytes.len() - 1] {
        assert!(Sac::load_state(&bytes[..cut]).is_err());
    }
}

#[test]
fn non_finite_parameters_and_losses_are_reported() {
    for engine in engines() {
        non_finite_reported(engine);
    }
}

fn non_finite_reported(engine: SacEngine) {
    let buf = filled_buffer(300, 2);
    let mut rng = derive_rng(0, &[4]);
    // A NaN critic weight: the critic loss is NaN, the update is refused, nothing changes.
    let mut sac = Sac::new(small_on(engine), 3, &[-2.0], &[2.0], 0).unwrap();
    sac.update(&buf, &mut rng).unwrap();
    let before = sac.save_state().unwrap();
    let mut bad = Sac::load_state(&before).unwrap();
    bad.set_actor_flat(&sac.actor_flat()).unwrap();
    let e = bad
        .set_actor_flat(&vec![f32::NAN; sac.actor_dim()])
        .unwrap_err();
    assert!(e.to_string().contains("index 0"), "{e}");
    // NaN reward in the buffer cannot happen (push refuses it), so inject through a
    // huge reward that overflows the squared error in f32.
    let mut huge = ReplayBuffer::new(10, 3, 1).unwrap();
    for _ in 0..10 {
        huge.push(&[0.0, 1.0, 0.0], &[0.0], 3.0e38, &[0.0, 1.0, 0.0], false)
            .unwrap();
    }
    let e = bad.update(&huge, &mut rng).unwrap_err();
    let msg = e.to_string();
    assert!(
        matches!(
            e,
            RlError::NonFiniteLoss {
                loss: "critic",
                update: 2,
                ..
            }
        ),
        "{msg}"
    );
    assert!(msg.contains("critic") && msg.contains("update 2"), "{msg}");
    // The refused update changed nothing: the state still saves, identical.
    assert_eq!(bad.save_state().unwrap(), before);
    assert_eq!(bad.updates(), 1);
    // Bad inputs.
    assert!(sac.act(&[0.0, f64::NAN, 0.0], &mut rng).is_err());
    assert!(sac.act_deterministic(&[0.0]).is_err());
    assert!(Sac::new(small(), 3, &[2.0], &[-2.0], 0).is_err());
    assert!(
        Sac::new(
            SacConfig {
                gamma: 2.0,
                ..small()
            },
            3,
            &[-2.0],
            &[2.0],
            0
        )
        .is_err()
    );
    let wrong = ReplayBuffer::new(10, 4, 1).unwrap();
    assert!(sac.update(&wrong, &mut rng).is_err());
}

/// The fused engine against burn's autodiff: the same losses on the first
/// update (the pre-step losses depend only on the shared initial state), and
/// runs that stay together over 200 updates. They are not bit-identical
/// (different summation orders), and Adam's step is about `lr · sign(g)`
/// early on, so a gradient that rounds to the other sign moves that weight
/// the other way: agreement is loose after the first update by design.
/// Needs the cargo feature `burn`.
#[cfg(feature = "burn")]
#[test]
fn fused_engine_agrees_with_burn() {
    let buf = filled_buffer(2000, 5);
    let run = |engine: SacEngine, n: usize| {
        let cfg = SacConfig {
            hidden: vec![64, 48],
            batch_size: 64,
            engine,
            ..SacConfig::sb3()
        };
        let mut sac = Sac::new(cfg, 3, &[-2.0], &[2.0], 21).unwrap();
        let mut rng = derive_rng(21, &[4]);
        let keys = [
            "losses/critic",
            "losses/actor",
            "losses/alpha",
            "charts/entropy",
            "charts/q_mean",
        ];
        let m: Vec<Vec<f64>> = (0..n)
            .map(|_| {
                let m = sac.update(&buf, &mut rng).unwrap();
                keys.iter().map(|k| m.get(k).unwrap()).collect()
            })
            .collect();
        (m, sac.actor_flat())
    };
    let (fused, pf) = run(SacEngine::Fused, 200);
    let (burn, pb) = run(SacEngine::Burn, 200);
    for (k, (f, b)) in fused[0].iter().zip(&burn[0]).enumerate() {
        assert!(
            (f - b).abs() <= 1e-5 * b.abs().max(1.0),
            "update 1, metric {k}: fused {f} burn {b}"
        );
    }
    // After the first step: the same weights up to the odd sign flip.
    let (_, p1f) = run(SacEngine::Fused, 1);
    let (_, p1b) = run(SacEngine::Burn, 1);
    let moved = p1f
        .iter()
        .zip(&p1b)
        .filter(|(a, b)| (*a - *b).abs() > 1e-6)
        .count();
    assert!(
        moved * 100 <= p1f.len(),
        "{moved} of {} actor weights differ after one update",
        p1f.len()
    );
    // 200 updates on: critic loss and Q within a few percent, the actors close.
    for k in [0, 4] {
        let (f, b) = (fused[199][k], burn[199][k]);
        assert!(
            (f - b).abs() <= 0.05 * b.abs().max(1.0),
            "update 200, metric {k}: fused {f} burn {b}"
        );
    }
    let dist = pf
        .iter()
        .zip(&pb)
        .map(|(a, b)| ((a - b) as f64).powi(2))
        .sum::<f64>()
        .sqrt();
    let norm = pb.iter().map(|&b| (b as f64).powi(2)).sum::<f64>().sqrt();
    assert!(
        dist < 0.02 * norm,
        "actors after 200 updates: |fused − burn| = {dist}, |burn| = {norm}"
    );
}

#[test]
fn flat_vector_round_trip_and_policy_agreement() {
    let sac = Sac::new(
        SacConfig {
            hidden: vec![17, 9],
            ..SacConfig::sb3()
        },
        3,
        &[-2.0],
        &[2.0],
        11,
    )
    .unwrap();
    let flat = sac.actor_flat();
    assert_eq!(flat.len(), sac.actor_dim());
    assert_eq!(flat.len(), sac.actor_layout().dim());
    let mut other = Sac::new(
        SacConfig {
            hidden: vec![17, 9],
            ..SacConfig::sb3()
        },
        3,
        &[-2.0],
        &[2.0],
        12,
    )
    .unwrap();
    assert_ne!(other.actor_flat(), flat);
    other.set_actor_flat(&flat).unwrap();
    assert_eq!(other.actor_flat(), flat);
    let pol = FlatPolicy::new(sac.actor_layout().clone(), &flat).unwrap();
    let obs = [0.1, -0.9, 0.4];
    let mut out = [0.0];
    pol.act(&obs, &mut out).unwrap();
    assert_eq!(out.to_vec(), sac.act_deterministic(&obs).unwrap());
    assert_eq!(out.to_vec(), other.act_deterministic(&obs).unwrap());
    // A change of the first mean-head weight changes the action; of the log-std head, not.
    let blocks = sac.actor_layout().blocks();
    let mut f2 = flat.clone();
    f2[blocks
        .iter()
        .find(|b| b.name == "log_std.bias")
        .unwrap()
        .offset] += 1.0;
    other.set_actor_flat(&f2).unwrap();
    assert_eq!(out.to_vec(), other.act_deterministic(&obs).unwrap());
    f2[blocks
        .iter()
        .find(|b| b.name == "mean.bias")
        .unwrap()
        .offset] += 1.0;
    other.set_actor_flat(&f2).unwrap();
    assert_ne!(out.to_vec(), other.act_deterministic(&obs).unwrap());
}

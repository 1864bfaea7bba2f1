//! The SAC engines against PyTorch running Stable-Baselines3's own SAC
//! modules and `SAC.train` loss lines on one fixed batch
//! (`scripts/reference/torch_sac/gen_reference.py` wrote
//! `tests/data/sac_torch_reference.json`): the critic, actor and temperature
//! losses and the gradient of each with respect to every parameter, from the
//! same weights, batch, reparameterisation noise and `log α`.
//!
//! Two reference cases: `sb3_epsilon0` is SB3's code with the squashed
//! Gaussian's `epsilon` at 0, the exact `log(1 − tanh² u)` the engines
//! compute; `sb3` is SB3 as shipped, `log(1 − tanh² u + 1e-6)`. The batch
//! keeps `1 − tanh² u ≥ 0.1`, where the 1e-6 moves values by about 1e-5 at
//! most, so both are held to the same f32 tolerance.

mod common;

use common::{
    HIGH, LOW, Reference, assert_agrees, compare, compare_scalars, critic_flat, data, floats, ours,
    tensor,
};
use rpsa_agents::{Batch, Sac, SacConfig, SacEngine};
use serde_json::Value;

/// The SB3 actor's parameter names in the order of our flat vector.
fn actor_names(n_hidden: usize) -> Vec<String> {
    let mut names = Vec::new();
    for l in 0..n_hidden {
        names.push(format!("latent_pi.{}.weight", 2 * l));
        names.push(format!("latent_pi.{}.bias", 2 * l));
    }
    for head in ["mu", "log_std"] {
        names.push(format!("{head}.weight"));
        names.push(format!("{head}.bias"));
    }
    names
}

/// The actor's flat vector from SB3's tensors (`param`) or gradients.
fn actor_flat(r: &Reference, src: &Value, param: bool) -> Vec<f32> {
    let mut flat = Vec::new();
    for name in actor_names(r.hidden().len()) {
        let (shape, _) = tensor(&r.json["actor"][&name]);
        flat.extend(ours(&shape, data(src, &name, param)));
    }
    flat
}

fn learner(r: &Reference, engine: SacEngine) -> Sac {
    let log_alpha = r.f64("log_alpha");
    let cfg = SacConfig {
        hidden: r.hidden(),
        batch_size: r.usize("batch"),
        gamma: r.f64("gamma"),
        init_alpha: log_alpha.exp(),
        target_entropy: Some(r.f64("target_entropy")),
        log_std_min: r.f64("log_std_min"),
        log_std_max: r.f64("log_std_max"),
        engine,
        ..SacConfig::sb3()
    };
    let (o, a) = (r.usize("obs_dim"), r.usize("act_dim"));
    assert_eq!(a, LOW.len());
    let mut sac = Sac::new(cfg, o, &LOW, &HIGH, 0).unwrap();
    // The learner's log α is the reference's, to the bit.
    assert_eq!(sac.alpha().ln() as f32, log_alpha as f32);
    let json = &r.json;
    sac.set_actor_flat(&actor_flat(r, &json["actor"], true))
        .unwrap();
    sac.set_critics_flat(
        &critic_flat(r, "critic", &json["critic"], true),
        &critic_flat(r, "critic", &json["critic_target"], true),
    )
    .unwrap();
    sac
}

fn batch(r: &Reference) -> (Batch, Vec<f32>) {
    let mut noise = floats(&r.json["eps_pi"]);
    noise.extend(floats(&r.json["eps_next"]));
    (common::batch(r), noise)
}

fn check_case(r: &Reference, engine: SacEngine, case: &str) -> f64 {
    let c = &r.json["cases"][case];
    assert!(c.is_object(), "case `{case}` missing");
    let mut sac = learner(r, engine);
    let (b, noise) = batch(r);
    let p = sac.probe(&b, &noise).unwrap();
    let mut bad = Vec::new();
    let scalars = [
        ("critic loss", p.critic_loss, "critic_loss"),
        ("actor loss", p.actor_loss, "actor_loss"),
        ("alpha loss", p.alpha_loss, "alpha_loss"),
        ("mean log pi", p.logp_mean, "logp_mean"),
        ("mean Q", p.q_mean, "q_mean"),
        (
            "d alpha loss / d log alpha",
            p.log_alpha_grad,
            "log_alpha_grad",
        ),
    ];
    let mut worst = compare_scalars(c, &scalars, &mut bad);
    let want = critic_flat(r, "critic", &c["critic_grad"], false);
    worst = worst.max(compare("critic gradient", &p.critic_grad, &want, &mut bad));
    let want = actor_flat(r, &c["actor_grad"], false);
    worst = worst.max(compare("actor gradient", &p.actor_grad, &want, &mut bad));
    assert_agrees(&format!("{engine:?} against PyTorch ({case})"), &bad, worst);
    worst
}

#[test]
fn engines_match_pytorch_sb3_losses_and_gradients() {
    let r = Reference::load("sac_torch_reference.json");
    for engine in SacEngine::built() {
        for case in ["sb3_epsilon0", "sb3"] {
            check_case(&r, engine, case);
        }
    }
}

/// The reference is not trivially met: its gradients are not near zero, and
/// a learner that reads the critic where the target belongs (the check's own
/// negative control) fails it. (That the log-std clamp holds on some rows and
/// not on others is asserted by the script.)
#[test]
fn the_reference_can_fail() {
    let r = Reference::load("sac_torch_reference.json");
    let c = &r.json["cases"]["sb3_epsilon0"];
    let ga = actor_flat(&r, &c["actor_grad"], false);
    let gc = critic_flat(&r, "critic", &c["critic_grad"], false);
    for g in [&ga, &gc] {
        assert!(g.iter().any(|x| x.abs() > 1e-2), "gradient all but zero");
    }
    let mut sac = learner(&r, SacEngine::Fused);
    let (b, noise) = batch(&r);

    // Target := critic: the critic loss and gradient must then disagree.
    let json = &r.json;
    let critic = critic_flat(&r, "critic", &json["critic"], true);
    sac.set_critics_flat(&critic, &critic).unwrap();
    let wrong = sac.probe(&b, &noise).unwrap();
    let mut bad = Vec::new();
    compare(
        "critic loss",
        &[wrong.critic_loss],
        &[c["critic_loss"].as_f64().unwrap() as f32],
        &mut bad,
    );
    assert!(!bad.is_empty(), "a wrong target passed the check");
}

#[test]
fn probe_refuses_bad_input_and_changes_nothing() {
    let r = Reference::load("sac_torch_reference.json");
    let mut sac = learner(&r, SacEngine::Fused);
    let before = sac.save_state().unwrap();
    let (b, noise) = batch(&r);
    let p1 = sac.probe(&b, &noise).unwrap();
    assert_eq!(sac.save_state().unwrap(), before);
    assert_eq!(sac.probe(&b, &noise).unwrap(), p1);
    let e = sac.probe(&b, &noise[1..]).unwrap_err().to_string();
    assert!(e.contains("probe noise"), "{e}");
    let mut nan = b.clone();
    nan.rewards[3] = f32::NAN;
    let e = sac.probe(&nan, &noise).unwrap_err().to_string();
    assert!(e.contains("rewards") && e.contains("index 3"), "{e}");
    let e = sac
        .set_critics_flat(&[0.0; 3], &[0.0; 3])
        .unwrap_err()
        .to_string();
    assert!(e.contains("critic flat vector"), "{e}");
}

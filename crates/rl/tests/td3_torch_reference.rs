//! The TD3 engine against PyTorch running Stable-Baselines3's own TD3
//! modules and `TD3.train` loss lines on one fixed batch
//! (`scripts/reference/torch_td3/gen_reference.py` wrote
//! `tests/data/td3_torch_reference.json`): the critic and actor losses and
//! the gradient of each with respect to every parameter, from the same
//! weights (targets moved off the online networks), batch and clipped
//! target policy smoothing noise.

mod common;

use common::{
    HIGH, LOW, Reference, assert_agrees, compare, compare_scalars, critic_flat, data, floats, ours,
    tensor,
};
use rpsa_agents::{Batch, Td3, Td3Config};
use serde_json::Value;

const FILE: &str = "td3_torch_reference.json";

/// SB3's TD3 actor `mu.{2l}` (Linear layers of one Sequential, the last
/// followed by Tanh) in the order of our flat vector: trunk, then mean head.
fn actor_flat(r: &Reference, shapes: &str, src: &Value, param: bool) -> Vec<f32> {
    let mut flat = Vec::new();
    for l in 0..r.hidden().len() + 1 {
        for part in ["weight", "bias"] {
            let name = format!("mu.{}.{part}", 2 * l);
            let (shape, _) = tensor(&r.json[shapes][&name]);
            flat.extend(ours(&shape, data(src, &name, param)));
        }
    }
    flat
}

fn learner(r: &Reference) -> Td3 {
    let cfg = Td3Config {
        hidden: r.hidden(),
        batch_size: r.usize("batch"),
        gamma: r.f64("gamma"),
        target_policy_noise: r.f64("target_policy_noise"),
        target_noise_clip: r.f64("target_noise_clip"),
        ..Td3Config::sb3_zoo()
    };
    let mut t = Td3::new(cfg, r.usize("obs_dim"), &LOW, &HIGH, 0).unwrap();
    let j = &r.json;
    t.set_networks_flat(
        &actor_flat(r, "actor", &j["actor"], true),
        &actor_flat(r, "actor", &j["actor_target"], true),
        &critic_flat(r, "critic", &j["critic"], true),
        &critic_flat(r, "critic", &j["critic_target"], true),
    )
    .unwrap();
    t
}

fn batch(r: &Reference) -> (Batch, Vec<f32>) {
    (common::batch(r), floats(&r.json["noise"]))
}

#[test]
fn td3_matches_pytorch_sb3_losses_and_gradients() {
    let r = Reference::load(FILE);
    let mut t = learner(&r);
    let (b, noise) = batch(&r);
    let p = t.probe(&b, &noise).unwrap();
    let j = &r.json;
    let mut bad = Vec::new();
    let scalars = [
        ("critic loss", p.critic_loss, "critic_loss"),
        ("actor loss", p.actor_loss, "actor_loss"),
        ("mean Q", p.q_mean, "q_mean"),
    ];
    let mut worst = compare_scalars(j, &scalars, &mut bad);
    let want = critic_flat(&r, "critic", &j["critic_grad"], false);
    worst = worst.max(compare("critic gradient", &p.critic_grad, &want, &mut bad));
    let want = actor_flat(&r, "actor", &j["actor_grad"], false);
    worst = worst.max(compare("actor gradient", &p.actor_grad, &want, &mut bad));
    assert_agrees("TD3 against PyTorch", &bad, worst);
}

/// The reference is not trivially met: the gradients are not near zero, and
/// learners that mix up the networks (the target actor for the actor, the
/// critic for its target) or drop the smoothing noise fail it.
#[test]
fn the_reference_can_fail() {
    let r = Reference::load(FILE);
    let j = &r.json;
    for key in ["actor_grad", "critic_grad"] {
        let g: Vec<f32> = j[key]
            .as_object()
            .unwrap()
            .values()
            .flat_map(floats)
            .collect();
        assert!(g.iter().any(|x| x.abs() > 1e-2), "{key} all but zero");
    }
    let (b, noise) = batch(&r);
    let want_c = j["critic_loss"].as_f64().unwrap() as f32;
    let want_a = j["actor_loss"].as_f64().unwrap() as f32;
    let fails = |t: &mut Td3, noise: &[f32], actor: bool| {
        let p = t.probe(&b, noise).unwrap();
        let mut bad = Vec::new();
        if actor {
            compare("actor loss", &[p.actor_loss], &[want_a], &mut bad);
        } else {
            compare("critic loss", &[p.critic_loss], &[want_c], &mut bad);
        }
        !bad.is_empty()
    };
    let actor = actor_flat(&r, "actor", &j["actor"], true);
    let actor_t = actor_flat(&r, "actor", &j["actor_target"], true);
    let critic = critic_flat(&r, "critic", &j["critic"], true);
    let critic_t = critic_flat(&r, "critic", &j["critic_target"], true);
    let mut t = learner(&r);
    t.set_networks_flat(&actor, &actor, &critic, &critic_t)
        .unwrap();
    assert!(fails(&mut t, &noise, false), "the actor as target passed");
    let mut t = learner(&r);
    t.set_networks_flat(&actor, &actor_t, &critic, &critic)
        .unwrap();
    assert!(fails(&mut t, &noise, false), "the critic as target passed");
    let mut t = learner(&r);
    assert!(
        fails(&mut t, &vec![0.0; noise.len()], false),
        "no smoothing noise passed"
    );
    let mut t = learner(&r);
    t.set_networks_flat(&actor_t, &actor_t, &critic, &critic_t)
        .unwrap();
    assert!(
        fails(&mut t, &noise, true),
        "the target actor's loss passed"
    );
}

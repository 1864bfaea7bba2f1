//! The normals OpenAI-ES draws: for `SEED DIM PAIRS GENERATIONS`, one JSON
//! line `[[[ε_k of generation t] for k < PAIRS] for t < GENERATIONS]`, taken
//! from [`OpenAiEs::noise`] after each `ask` (they depend on the seed, t and k
//! only). `scripts/reference/openai_es/openai_es_numpy.py` feeds them to its
//! NumPy transcription.
//!
//! `cargo run -p rpsa-es --example openai_es_normals -- 11 6 4 50`

use rpsa_es::{OpenAiEs, OpenAiEsConfig, Strategy};

fn main() {
    let args: Vec<u64> = std::env::args()
        .skip(1)
        .map(|a| a.parse().expect("SEED DIM PAIRS GENERATIONS: integers"))
        .collect();
    let [seed, dim, pairs, generations] = args[..] else {
        panic!("usage: openai_es_normals SEED DIM PAIRS GENERATIONS");
    };
    let (n, half) = (dim as usize, pairs as usize);
    let cfg = OpenAiEsConfig {
        seed,
        lambda: Some(2 * half),
        ..OpenAiEsConfig::default()
    };
    let mut es = OpenAiEs::new(cfg, vec![0.0; n], 1.0).expect("a valid case");
    let mut out = Vec::new();
    for _ in 0..generations {
        es.ask();
        let gen_: Vec<Vec<f64>> = es.noise()[..half * n]
            .chunks_exact(n)
            .map(<[f64]>::to_vec)
            .collect();
        out.push(gen_);
        es.tell(&vec![0.0; 2 * half]).expect("tell");
    }
    println!("{}", serde_json::to_string(&out).expect("json"));
}

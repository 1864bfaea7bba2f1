//! Prints r (eq. 18), ψ and λ per generation of RPSA-R1-ES on the sphere.
//! `cargo run --release -p rpsa-es --example trace -- DIM NOISE R_STAR C_LAMBDA GENS`
use std::ops::ControlFlow;

use rpsa_es::functions::{Noise, NoisyProblem, Problem, TestFunction};
use rpsa_es::{Driver, InitialMean, R1es, R1esConfig, Rpsa, RpsaConfig, Stopping};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let a: Vec<String> = std::env::args().skip(1).collect();
    let dim: usize = a[0].parse()?;
    let noise: Noise = a[1].parse()?;
    let r_star: f64 = a[2].parse()?;
    let c_lambda: f64 = a[3].parse()?;
    let gens: u64 = a[4].parse()?;
    let m0 = InitialMean::Uniform {
        lo: -10.0,
        hi: 10.0,
    }
    .sample(dim, 0);
    let rpsa = RpsaConfig {
        r_star,
        c_lambda,
        ..RpsaConfig::default()
    };
    let mut p = NoisyProblem::new(Problem::new(TestFunction::Sphere, dim), noise, 0);
    let stop = Stopping {
        max_generations: Some(gens),
        ..Stopping::default()
    };
    let mut rs = Vec::new();
    let s = Driver::new(
        Rpsa::new(R1es::new(R1esConfig::default(), m0, 20.0 / 3.0)?, rpsa)?,
        stop,
    )
    .run(
        |x| p.eval(x),
        |m| {
            let r = m.get("es/rpsa_r").unwrap_or(f64::NAN);
            rs.push(r);
            let g = m.get("es/generation").unwrap_or(0.0);
            if (g as u64).is_multiple_of((gens / 20).max(1)) {
                println!(
                    "g {g:5} r {r:+.3} psi {:+.3} lambda {:4} sigma {:.3e} best {:.3e}",
                    m.get("es/rpsa_psi").unwrap_or(0.0),
                    m.get("es/lambda").unwrap_or(0.0),
                    m.get("es/sigma").unwrap_or(0.0),
                    m.get("es/best_f").unwrap_or(0.0)
                );
            }
            ControlFlow::Continue(())
        },
    )?;
    let mean_r = rs.iter().filter(|v| v.is_finite()).sum::<f64>() / rs.len() as f64;
    println!("{s:?} mean r {mean_r:.4}");
    Ok(())
}

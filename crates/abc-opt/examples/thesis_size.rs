//! Thesis-size comparison (80 stages, Δ = 0.01, 50 bees × 50 iterations) on the synthetic climb:
//! DP optimum (within its grid), thesis colony, default colony, and how many transitions the
//! default colony needed to reach the thesis colony's final cost.
//!
//! `cargo run --release -p abc-opt --example thesis_size [FIRST_SEED LAST_SEED]`

use abc_opt::synthetic::BoostClimb;
use abc_opt::{Abc, AbcConfig, DynamicProgramming, ThesisAbc, ThesisAbcConfig};

fn main() {
    let seeds: Vec<u64> = std::env::args()
        .skip(1)
        .map(|a| a.parse().expect("seeds are integers"))
        .collect();
    let (first, last) = match seeds[..] {
        [a, b] => (a, b),
        _ => (1, 10),
    };
    println!(
        "seed   DP g        thesis g   (transitions)   default g   reached thesis after   ratio"
    );
    for seed in first..=last {
        let p = BoostClimb::thesis_size(80, 0.01, seed);
        let dp = DynamicProgramming::default().solve(&p).expect("DP fits");
        let thesis = ThesisAbc::new(ThesisAbcConfig {
            population: 50,
            iterations: 50,
            seed,
        })
        .solve(&p);
        let ours = Abc::new(AbcConfig {
            seed,
            max_iterations: 200,
            stall_iterations: 40,
            ..Default::default()
        })
        .solve(&p, None);
        let reach = ours.evaluations_to_reach(thesis.cost);
        println!(
            "{seed:>4}   {:.4}   {:.4}   ({:>6})        {:.4}   {:>8}               {}",
            dp.cost,
            thesis.cost,
            thesis.evaluations,
            ours.cost,
            reach.map_or("never".into(), |r| r.to_string()),
            reach.map_or("-".into(), |r| format!(
                "{:.1}x",
                thesis.evaluations as f64 / r as f64
            )),
        );
    }
}

//! Runs the step in a tight loop over the reference operating points, for profilers:
//! `STEPS=2000000 cargo run --release -p hev-model --example step_loop [VEHICLE_TOML] [prepared]`
//! (default: the real car, plain step).
fn main() {
    let mut args = std::env::args().skip(1);
    let v = match args.next().filter(|a| a != "-") {
        Some(p) => hev_model::Vehicle::load(p).unwrap(),
        None => hev_model::Vehicle::ioniq().unwrap(),
    };
    let prepared = args.next().as_deref() == Some("prepared");
    let n: u32 = std::env::var("STEPS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(200_000);
    let points = hev_model::operating_points::reference_points();
    let preps = points.map(|p| v.prepare(p.state.speed_mps, &p.segment));
    let mut acc = 0.0;
    for i in 0..n {
        let k = i as usize % points.len();
        let p = &points[k];
        let o = if prepared {
            v.step_prepared(&preps[k], std::hint::black_box(&p.state), p.demand)
        } else {
            v.step(std::hint::black_box(&p.state), p.demand, &p.segment)
        };
        acc += o.fuel_g;
    }
    println!("{acc}");
}

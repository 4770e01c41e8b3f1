//! Runs the step in a tight loop (for profilers):
//! `cargo run --release -p hev-model --example step_loop [VEHICLE_TOML]` (default: the real car).
fn main() {
    let v = match std::env::args().nth(1) {
        Some(p) => hev_model::Vehicle::load(p).unwrap(),
        None => hev_model::Vehicle::ioniq().unwrap(),
    };
    let seg = hev_model::Segment {
        length_m: 50.0,
        grade: 0.0,
        target_speed_mps: 19.44,
        max_speed_mps: 25.0,
        coast: true,
        dwell_s: 0.0,
    };
    let s = hev_model::VehicleState::new(19.44, 0.6, 4);
    let mut acc = 0.0;
    for i in 0..200_000u32 {
        let o = v.step(
            std::hint::black_box(&s),
            std::hint::black_box((i % 3) as f64 * 0.0),
            &seg,
        );
        acc += o.fuel_g;
    }
    println!("{acc}");
}

//! The split memo (`ems::split_memo`) steps exactly as the plain step does, whatever the memo
//! holds: states that a recorded split serves and states it does not, other demands, other
//! preparations and other stages in the same slot.

mod common;

use common::segment;
use ems::split_memo;
use hev_model::{Vehicle, VehicleState};

/// States at `speed` across the SoC window (and below SoC_min), in every gear, engine off and
/// on, settled and just switched.
fn states(speed_mps: f64) -> Vec<VehicleState> {
    let mut out = Vec::new();
    for soc in [0.35, 0.4005, 0.45, 0.55, 0.6, 0.60001, 0.7, 0.79, 0.8] {
        for gear in 1..=6 {
            for (on, clock) in [(true, 1e3), (false, 1e3), (true, 1.0), (false, 0.5)] {
                out.push(VehicleState {
                    engine_on: on,
                    engine_state_s: clock,
                    ..VehicleState::new(speed_mps, soc, gear)
                });
            }
        }
    }
    out
}

#[test]
fn the_memo_steps_as_the_plain_step_whatever_its_slots_hold() {
    let v = Vehicle::ioniq().unwrap().with_soc_window(0.4, 0.8).unwrap();
    let levels = 11;
    let demands: Vec<f64> = (0..levels).map(|k| -1.0 + 0.2 * k as f64).collect();
    let segments = [
        (segment(0.0, 80.0, 0.0), 80.0),
        (segment(0.12, 60.0, 0.0), 60.0),
        (segment(-0.09, 90.0, 0.0), 90.0),
        (segment(0.0, 0.0, 30.0), 20.0),
        (segment(0.02, 15.0, 0.0), 0.0),
    ];
    let mut checked = 0;
    for (stage, (seg, kmh)) in segments.iter().enumerate() {
        let speed = kmh / 3.6;
        let prep = v.prepare(speed, seg);
        // Two preparations of the same segment and another segment, all at this stage: a slot
        // must never serve a preparation it was not made on.
        let other = v.prepare(speed, &segment(seg.grade + 0.03, *kmh, 0.0));
        let (a, b) = (
            split_memo::next_preparation(),
            split_memo::next_preparation(),
        );
        // The demand's own slot, then every demand through one slot (level 0); then the same
        // with the other preparation stepped in between through the same slots.
        for interleaved in [false, true] {
            for s in states(speed) {
                for (k, &u) in demands.iter().enumerate() {
                    let o = v.step_prepared(&prep, &s, u);
                    let plain = (o.next, o.fuel_g);
                    for level in [k, 0] {
                        let memo = split_memo::step(&v, &prep, a, stage, level, levels, &s, u);
                        assert_eq!(memo, plain, "stage {stage} demand {u} level {level} {s:?}");
                        checked += 1;
                        if interleaved {
                            let o = v.step_prepared(&other, &s, u);
                            let want = (o.next, o.fuel_g);
                            let o = split_memo::step(&v, &other, b, stage, level, levels, &s, u);
                            assert_eq!(o, want, "other preparation, stage {stage}");
                            // A later stage of the same preparation in the same slot.
                            let later = stage + split_memo::SLOTS;
                            let o = split_memo::step(&v, &other, a, later, level, levels, &s, u);
                            assert_eq!(o, want, "stage {later} of preparation {a}");
                            checked += 2;
                        }
                    }
                }
            }
        }
    }
    assert!(checked > 10_000);
}

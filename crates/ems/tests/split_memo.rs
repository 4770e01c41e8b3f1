//! The split memo (`ems::split_memo`) steps exactly as the plain step does, whatever the memo
//! holds: states that a recorded split serves and states it does not, other demands, other
//! prepared steps in the same slot; and a receding horizon's next problem keeps the prepared
//! steps (with their splits) of the segments it shares with the last, stepping as if it had
//! prepared them afresh.

mod common;

use abc_opt::Problem;
use common::segment;
use ems::hev_problem::{DemandLattice, HevProblem, Preparation};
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
        // Two identities of the same step and another segment's step, under a third identity
        // that maps to `a`'s slots: a slot must never serve a step it was not made on.
        let other = v.prepare(speed, &segment(seg.grade + 0.03, *kmh, 0.0));
        let (a, b) = (
            split_memo::next_preparation(),
            split_memo::next_preparation(),
        );
        let same_slots = a + split_memo::SLOTS as u64;
        // The demand's own slot, then every demand through one slot (level 0); then the same
        // with the other preparation stepped in between through the same slots.
        for interleaved in [false, true] {
            for s in states(speed) {
                for (k, &u) in demands.iter().enumerate() {
                    let o = v.step_prepared(&prep, &s, u);
                    let plain = (o.next, o.fuel_g);
                    for level in [k, 0] {
                        let memo = split_memo::step(&v, &prep, a, level, levels, &s, u);
                        assert_eq!(memo, plain, "stage {stage} demand {u} level {level} {s:?}");
                        checked += 1;
                        if interleaved {
                            let o = v.step_prepared(&other, &s, u);
                            let want = (o.next, o.fuel_g);
                            let o = split_memo::step(&v, &other, b, level, levels, &s, u);
                            assert_eq!(o, want, "other step, stage {stage}");
                            let o = split_memo::step(&v, &other, same_slots, level, levels, &s, u);
                            assert_eq!(o, want, "other step in the same slots, stage {stage}");
                            checked += 2;
                        }
                    }
                }
            }
        }
    }
    assert!(checked > 10_000);
}

/// Each replan of a receding horizon one segment on keeps the steps of the segments the last
/// one also had (so their splits), and its transitions are exactly those of a problem that
/// prepared every step afresh; a segment that changed, a new entry speed or another vehicle is
/// prepared again.
#[test]
fn a_receding_horizon_keeps_the_steps_it_shares_with_the_last_replan() {
    let v = Vehicle::ioniq().unwrap().with_soc_window(0.4, 0.8).unwrap();
    let mut road: Vec<_> = (0..40)
        .map(|k| segment(0.06 * ((k as f64) * 0.7).sin(), 70.0 + (k % 3) as f64, 0.0))
        .collect();
    // From the sixth replan on, the horizon reports segment 20 steeper than before.
    let mut revised = road.clone();
    revised[20].grade += 0.02;
    let lattice = DemandLattice::default().lattice();
    let problem = |road: &[_], from: usize, to: usize, speed: f64, prep: Preparation| {
        let s0 = VehicleState::new(speed, 0.6, 3);
        HevProblem::new(&v, road[from..to].to_vec(), s0, 0.6, lattice).with_prepared(prep)
    };
    let speed = 70.0 / 3.6;
    let mut last = problem(&road, 0, 30, speed, Preparation::default());
    assert_eq!(last.prepared_steps_kept(), 0);
    for from in 1..12 {
        if from == 6 {
            road.clone_from(&revised);
        }
        // The entry speed the last replan's first step aimed for, as a receding horizon's is.
        let entry = {
            let mut s = VehicleState::new(speed, 0.6, 3);
            for seg in &road[..from] {
                s = v.step(&s, 0.0, seg).next;
            }
            s.speed_mps
        };
        let to = (from + 30).min(road.len());
        let fresh = problem(&road, from, to, entry, Preparation::default());
        let kept = problem(&road, from, to, entry, last.take_prepared());
        let kept_steps = kept.prepared_steps_kept();
        // All but the new last segment's step (and the revised segment's, once).
        let want = to - from - usize::from(to == from + 30) - usize::from(from == 6);
        assert_eq!(kept_steps, want, "from {from}");
        let mut s = fresh.initial_state();
        for stage in 0..to - from {
            for level in (0..lattice.levels).step_by(7) {
                let u = lattice.value(level);
                let (a, b) = (
                    fresh.transition(stage, &s, u),
                    kept.transition(stage, &s, u),
                );
                assert_eq!(
                    (a.next, a.cost),
                    (b.next, b.cost),
                    "from {from} stage {stage}"
                );
                // Twice: the second time through a split the first one recorded.
                let b = kept.transition(stage, &s, u);
                assert_eq!(
                    (a.next, a.cost),
                    (b.next, b.cost),
                    "from {from} stage {stage}"
                );
            }
            s = fresh.transition(stage, &s, 0.0).next;
        }
        last = kept;
    }
    // Another entry speed is another first step (the next ones start at its aimed end speed,
    // the segment's target, as before); another vehicle keeps nothing.
    let prep = last.take_prepared();
    let again = problem(&road, 12, 40, speed + 1.0, prep.clone());
    assert_eq!(again.prepared_steps_kept(), 40 - 12 - 1);
    let other = Vehicle::ioniq().unwrap().with_soc_window(0.5, 0.8).unwrap();
    let s0 = VehicleState::new(speed, 0.6, 3);
    let theirs =
        HevProblem::new(&other, road[11..40].to_vec(), s0, 0.6, lattice).with_prepared(prep);
    assert_eq!(theirs.prepared_steps_kept(), 0);
}

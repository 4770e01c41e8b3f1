//! Provider → reconstructor reproduces the route's grade over the whole horizon.

use ehorizon::{
    Message, Provider, ProviderConfig, Reconstructor, ReconstructorConfig, Route, Scenario,
    ScenarioParams,
};
use rand::{Rng, SeedableRng};

/// Drives the car along the route segment by segment and checks the reconstructed horizon
/// against the route at every step. Returns the number of segments checked.
fn drive_and_check(route: &Route, cfg: ProviderConfig) -> usize {
    let mut p = Provider::new(route, cfg).unwrap();
    let mut r = Reconstructor::new(ReconstructorConfig {
        trailing_m: cfg.trailing_m,
        ..Default::default()
    });
    let l = route.segment_length_m();
    let n = route.segment_count();
    let horizon_segs = (cfg.horizon_m / l).floor() as usize;
    let mut msgs: Vec<Message> = Vec::new();
    let mut ahead = Vec::new();
    let mut checked = 0;
    for i in 0..n {
        msgs.clear();
        p.advance(i as f64 * l, 20.0, &mut msgs);
        for m in &msgs {
            // Through the CAN frame form, as a car would receive them.
            let decoded = Message::decode(m.encode()).unwrap();
            r.push(&decoded).unwrap();
        }
        let expect = horizon_segs.min(n - i);
        r.segments_ahead(l, expect + 3, &mut ahead);
        for (k, a) in ahead.iter().take(expect).enumerate() {
            let g = a.unwrap_or_else(|| panic!("segment {} unknown at car segment {i}", i + k));
            let truth = route.grade()[i + k];
            assert!(
                (g - truth).abs() <= 0.0005 + 1e-12,
                "segment {}: {g} vs {truth}",
                i + k
            );
            checked += 1;
        }
        // Never beyond what was sent.
        assert!(
            ahead[expect..].iter().all(Option::is_none),
            "claims beyond the horizon at {i}"
        );
        assert!(
            (r.known_ahead_m() - expect as f64 * l).abs() < 1e-6,
            "known {} at {i}",
            r.known_ahead_m()
        );
    }
    checked
}

#[test]
fn four_scenarios_round_trip_within_encoding_resolution() {
    for s in Scenario::ALL {
        for seg in [25.0, 50.0] {
            let route = s
                .route(&ScenarioParams {
                    segment_length_m: seg,
                    ..Default::default()
                })
                .unwrap();
            let checked = drive_and_check(&route, ProviderConfig::default());
            assert!(checked > 1000, "{} checked {checked}", s.name());
        }
    }
}

#[test]
fn random_60_km_route_round_trips_across_offset_wraps() {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    let mut sections = Vec::new();
    let mut len = 0.0;
    while len < 60_000.0 {
        let l = rng.random_range(100.0..3000.0f64).round();
        sections.push((l, rng.random_range(-0.09..0.09)));
        len += l;
    }
    let route = Route::from_sections("random", "test", &sections, 300.0, 50.0).unwrap();
    assert!(route.length_m() >= 50_000.0);
    let checked = drive_and_check(&route, ProviderConfig::default());
    // The offset wraps every 8191 m: 60 km wraps seven times.
    assert!(checked > 100_000, "checked {checked}");
}

#[test]
fn provider_rejects_a_horizon_the_offset_cannot_address() {
    let route = Scenario::Hill.route(&ScenarioParams::default()).unwrap();
    let cfg = ProviderConfig {
        horizon_m: 8100.0,
        trailing_m: 100.0,
        ..Default::default()
    };
    let err = Provider::new(&route, cfg).unwrap_err().to_string();
    assert!(err.contains("horizon_m") && err.contains("8190"), "{err}");
}

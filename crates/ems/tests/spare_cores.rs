//! A busy machine: with another process spinning on a core, the receding-horizon colony's warm
//! replans run on one thread (`ems::spare_cores`) and find the plans the pool finds, and the
//! live supervisor says so in its log.

use ehorizon::{CruiseParams, Provider, ProviderConfig, Scenario, ScenarioParams, SpeedPlan};
use ems::receding_abc::{RecedingAbc, RecedingAbcConfig};
use ems::rule_based::RuleBasedParams;
use ems::supervisor::{Level, Observer, StateReport, Supervisor, Targets};
use ems::{run_closed_loop, LoopConfig};
use hev_model::Vehicle;

/// A pool of two workers (the busy-machine test pins them with itself).
fn two_workers() -> rayon::ThreadPool {
    rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .unwrap()
}

/// The demands applied and the replans run on one thread, on a pool of two workers.
fn drive(load_aware: bool) -> (Vec<f64>, u64) {
    let vehicle = Vehicle::ioniq().unwrap().with_soc_window(0.4, 0.8).unwrap();
    let route = Scenario::Descent
        .route(&ScenarioParams {
            section_length_m: 800.0,
            ..Default::default()
        })
        .unwrap();
    let speed = SpeedPlan::cruise(&route, &CruiseParams::thesis_default()).unwrap();
    let cfg = LoopConfig {
        soc_init: 0.6,
        ..Default::default()
    };
    two_workers().install(|| {
        let mut c = RecedingAbc::new(
            vehicle.clone(),
            RecedingAbcConfig {
                deadline_s: Some(60.0),
                load_aware,
                ..Default::default()
            },
        );
        let r = run_closed_loop(&vehicle, &route, &speed, &mut c, &cfg).unwrap();
        let demands = r.trace.iter().map(|t| t.demand).collect();
        (demands, c.serial_replans())
    })
}

/// What a live supervisor logs over the first eight segments of the hill (on a pool of two).
fn live_notes() -> Vec<(Level, String)> {
    #[derive(Default)]
    struct Notes(Vec<(Level, String)>);
    impl Observer for Notes {
        fn log(&mut self, _t: f64, level: Level, message: String) {
            self.0.push((level, message));
        }
    }
    let vehicle = Vehicle::ioniq().unwrap();
    let route = Scenario::Hill.route(&ScenarioParams::default()).unwrap();
    let mut provider = Provider::new(&route, ProviderConfig::default()).unwrap();
    let mut notes = Notes::default();
    two_workers().install(|| {
        let mut s = Supervisor::new(
            &vehicle,
            RuleBasedParams::default(),
            Targets::Constant(19.4),
            50.0,
            RecedingAbcConfig::default(),
            None,
        );
        let mut messages = Vec::new();
        for k in 0..8 {
            let x = 50.0 * k as f64;
            messages.clear();
            provider.advance(x, 19.4, &mut messages);
            for m in &messages {
                s.frame(0.0, m, &mut notes);
            }
            let state = StateReport {
                position_m: x,
                speed_mps: 19.4,
                soc: 0.6,
                gear: 5,
                engine_on: None,
            };
            s.state(0.0, &state, &mut notes).unwrap();
        }
    });
    notes.0
}

/// The first two CPUs this thread may run on, if it may run on two.
#[cfg(target_os = "linux")]
fn two_cpus() -> Option<[usize; 2]> {
    // SAFETY: a zeroed cpu_set_t filled by the kernel, read with the libc macros.
    unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        assert_eq!(
            libc::sched_getaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &mut set),
            0
        );
        let mut cpus = (0..libc::CPU_SETSIZE as usize).filter(|&c| libc::CPU_ISSET(c, &set));
        Some([cpus.next()?, cpus.next()?])
    }
}

/// Pins a thread (0: this one) or process to `cpus`.
#[cfg(target_os = "linux")]
fn pin(pid: libc::pid_t, cpus: &[usize]) {
    // SAFETY: a zeroed cpu_set_t filled with the libc macro, handed to the kernel.
    unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        for &c in cpus {
            libc::CPU_SET(c, &mut set);
        }
        assert_eq!(
            libc::sched_setaffinity(pid, std::mem::size_of::<libc::cpu_set_t>(), &set),
            0
        );
    }
}

/// On two CPUs (this test and its pool pinned there, whatever the machine's size), a busy loop
/// pinned to one of them leaves about one core: the warm replans run on one thread.
#[cfg(target_os = "linux")]
#[test]
fn with_another_process_on_a_core_warm_replans_run_on_one_thread_and_plan_the_same() {
    let Some(cpus) = two_cpus() else {
        eprintln!("skipped: this test needs two CPUs");
        return;
    };
    // The pools built below inherit this thread's CPUs.
    pin(0, &cpus);
    let (pool_demands, pool_serial) = drive(false);
    assert_eq!(pool_serial, 0, "load_aware: false always uses the pool");
    let mut spinner = std::process::Command::new("sh")
        .args(["-c", "while :; do :; done"])
        .spawn()
        .expect("sh");
    pin(spinner.id() as libc::pid_t, &cpus[1..]);
    std::thread::sleep(std::time::Duration::from_millis(100));
    let (demands, serial) = drive(true);
    let notes = live_notes();
    spinner.kill().unwrap();
    spinner.wait().unwrap();
    assert!(
        notes
            .iter()
            .any(|(level, m)| *level == Level::Info && m.contains("replans run on one thread")),
        "the supervisor's log: {notes:?}"
    );
    assert_eq!(demands, pool_demands);
    let warm = demands.len() as u64 - 1;
    assert!(
        serial * 2 > warm,
        "{serial} of {warm} warm replans on one thread with a core taken"
    );
}

//! The binary as installed on a board: a copy of it, run with the source tree out of reach.
//!
//! The repository is hidden behind an empty tmpfs in a private mount namespace (`unshare -m`,
//! which needs root or user namespaces). Where that is impossible the test says so and passes,
//! unless `HEVMPC_REQUIRE_UNSHARE=1` (set by `.ci/run`), which makes it fail instead.

use std::process::Command;

use super::{dir, workspace};

/// Whether this machine can make a private mount namespace.
fn can_unshare() -> bool {
    Command::new("unshare")
        .args(["-m", "--propagation", "private", "true"])
        .output()
        .map(|o| o.status.success())
        .unwrap_or(false)
}

#[test]
fn installed_binary_needs_no_source_tree() {
    if !can_unshare() {
        assert!(
            std::env::var("HEVMPC_REQUIRE_UNSHARE").as_deref() != Ok("1"),
            "HEVMPC_REQUIRE_UNSHARE=1 but `unshare -m` does not work here"
        );
        eprintln!("skipped: `unshare -m` is not available (run as root to check)");
        return;
    }
    let d = dir("installed");
    let exe = d.join("hevmpc");
    std::fs::copy(env!("CARGO_BIN_EXE_hevmpc"), &exe).unwrap();
    std::fs::write(
        d.join("grid.toml"),
        "controller = \"rule-based\"\nseed = 1\n[[scenario]]\nname = \"hill\"\nv_entry_kmh = [70]\nv_max_kmh = [90]\nv_min_kmh = 50\nsoc_init_pct = [60]\nsoc_min_below_init_pct = 20\nsection_length_m = 300\n",
    )
    .unwrap();
    std::fs::write(
        d.join("live.jsonl"),
        "{\"t\": 0, \"state\": {\"position_m\": 0, \"speed_mps\": 19.4, \"soc\": 0.6, \"gear\": 5}}\n\
         {\"t\": 3, \"state\": {\"position_m\": 55, \"speed_mps\": 19.4, \"soc\": 0.6, \"gear\": 5}}\n\
         {\"end\": true}\n",
    )
    .unwrap();
    let repo = workspace().canonicalize().unwrap();
    assert!(
        !d.starts_with(&repo),
        "the scratch folder must lie outside the repository"
    );
    // Every step must succeed; `set -e` stops at the first that does not, and says which.
    let script = format!(
        r#"set -eux
mount -t tmpfs none "{repo}"
test -z "$(ls -A "{repo}")"
cd "{d}"
./hevmpc route --scenario hill --section-length 300 -o hill.mcap
./hevmpc replay hill.mcap --controller rule-based --json replay.json
./hevmpc replay hill.mcap --controller abc --vehicle ioniq-hybrid-2020-thesis --threads 1
./hevmpc compare hill.mcap --threads 1 --csv compare.csv
./hevmpc run --speed-from hill.mcap < live.jsonl > commands.jsonl
./hevmpc sweep --grid grid.toml --out sweep --quiet --threads 1
./hevmpc sweep --out sweep --merge
./hevmpc data export exported
./hevmpc replay hill.mcap --controller rule-based --vehicle exported/vehicles/ioniq-hybrid-2020/vehicle.toml --rule-based exported/controllers/rule-based.toml --json exported.json
"#,
        repo = repo.display(),
        d = d.display()
    );
    let out = Command::new("unshare")
        .args(["-m", "--propagation", "private", "sh", "-c", &script])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "a command failed without the source tree:\n{}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    let json = |name: &str| -> serde_json::Value {
        serde_json::from_str(&std::fs::read_to_string(d.join(name)).unwrap()).unwrap()
    };
    let replay = json("replay.json");
    assert!(replay["fuel_g"].as_f64().unwrap() > 0.0);
    // The exported files are the embedded ones: the same run gives the same result.
    assert_eq!(replay, json("exported.json"));
    let compare = std::fs::read_to_string(d.join("compare.csv")).unwrap();
    assert_eq!(compare.lines().count(), 8, "{compare}");
    let commands = std::fs::read_to_string(d.join("commands.jsonl")).unwrap();
    assert_eq!(commands.lines().count(), 2, "{commands}");
    assert!(d.join("sweep/results.csv").exists());
    for f in [
        "vehicles/ioniq-hybrid-2020/vehicle.toml",
        "vehicles/ioniq-hybrid-2020-thesis/engine_fuel_map.csv",
        "controllers/rule-based.toml",
    ] {
        assert_eq!(
            std::fs::read_to_string(d.join("exported").join(f)).unwrap(),
            std::fs::read_to_string(repo.join("data").join(f)).unwrap(),
            "{f}"
        );
    }
}

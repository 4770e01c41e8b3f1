//! Loading vehicles: the shipped one loads and reproduces from its sources; bad files are named.

use std::fs;
use std::path::{Path, PathBuf};

use hev_model::{ModelError, Vehicle};

/// The thesis profile: the variants below edit its thesis values.
fn shipped_dir() -> PathBuf {
    Vehicle::thesis_path().parent().unwrap().to_path_buf()
}

fn real_dir() -> PathBuf {
    Vehicle::default_path().parent().unwrap().to_path_buf()
}

/// A vehicle TOML in a temp dir that is removed when the variant is dropped.
struct Variant {
    _dir: tempfile::TempDir,
    toml: PathBuf,
}

impl std::ops::Deref for Variant {
    type Target = Path;
    fn deref(&self) -> &Path {
        &self.toml
    }
}

impl AsRef<Path> for Variant {
    fn as_ref(&self) -> &Path {
        &self.toml
    }
}

/// A copy of the shipped vehicle in a temp dir, with `edit` applied to one file.
fn variant(name: &str, file: &str, edit: impl Fn(String) -> String) -> Variant {
    let tmp = tempfile::Builder::new()
        .prefix(&format!("hevmpc-vehicle-{name}-"))
        .tempdir()
        .unwrap();
    let dir = tmp.path();
    for entry in fs::read_dir(shipped_dir()).unwrap() {
        let p = entry.unwrap().path();
        fs::copy(&p, dir.join(p.file_name().unwrap())).unwrap();
    }
    let target = dir.join(file);
    let text = fs::read_to_string(&target).unwrap();
    fs::write(&target, edit(text)).unwrap();
    Variant {
        toml: dir.join("vehicle.toml"),
        _dir: tmp,
    }
}

fn error_text(path: &Path) -> String {
    match Vehicle::load(path) {
        Ok(_) => panic!("{} should not load", path.display()),
        Err(e) => e.to_string(),
    }
}

#[test]
fn shipped_thesis_profile_loads_with_thesis_values() {
    let v = Vehicle::ioniq_thesis().unwrap();
    assert_eq!(v.mass_kg(), 1600.0);
    assert_eq!(v.gear_count(), 6);
    assert_eq!(v.battery().capacity_ah, 5.3);
    assert_eq!(v.engine().lhv_j_per_g, 43_400.0);
    // Motor: 170 Nm peak, 32 kW constant-power region.
    let w = hev_model::units::rpm_to_rad_s(3000.0);
    assert!((v.motor().max_torque.eval(0.0) - 170.0).abs() < 1e-9);
    assert!((v.motor().max_torque.eval(w) * w - 32_000.0).abs() < 400.0);
    // Engine: 147 Nm at 4000 rpm, 77 kW at 5700 rpm.
    assert!(
        (v.engine()
            .max_torque
            .eval(hev_model::units::rpm_to_rad_s(4000.0))
            - 147.0)
            .abs()
            < 1e-9
    );
    let w = hev_model::units::rpm_to_rad_s(5700.0);
    assert!((v.engine().max_torque.eval(w) * w - 77_000.0).abs() < 100.0);
}

#[test]
fn shipped_maps_are_reproduced_by_the_generator() {
    let sources = shipped_dir().join("../../sources");
    let built = [
        (
            shipped_dir(),
            hev_model::mapgen::build_ioniq_maps(&sources).unwrap(),
        ),
        (
            real_dir(),
            hev_model::mapgen::build_ioniq_real_maps(&sources).unwrap(),
        ),
    ];
    for (dir, files) in built {
        for (name, text) in files {
            let shipped = fs::read_to_string(dir.join(&name)).unwrap();
            assert!(shipped == text, "{}/{name} differs from its generator: run `cargo run -p hev-model --features mapgen --example build_ioniq_maps`", dir.display());
        }
    }
    let err = hev_model::mapgen::prius_willans_check(&sources).unwrap();
    assert!(err < 0.025, "Willans form vs ADVISOR Prius table: {err}");
}

#[test]
fn negative_mass_names_file_field_and_value() {
    let p = variant("mass", "vehicle.toml", |t| {
        t.replace("mass_kg = 1600.0", "mass_kg = -5.0")
    });
    let e = error_text(&p);
    assert!(
        e.contains("vehicle.toml") && e.contains("chassis.mass_kg") && e.contains("-5"),
        "{e}"
    );
}

#[test]
fn efficiency_above_one_is_rejected() {
    let p = variant("eff", "vehicle.toml", |t| {
        t.replace(
            "final_drive_efficiency = 0.97",
            "final_drive_efficiency = 1.2",
        )
    });
    let e = error_text(&p);
    assert!(
        e.contains("transmission.final_drive_efficiency") && e.contains("1.2"),
        "{e}"
    );
}

#[test]
fn unknown_field_and_bad_syntax_are_parse_errors() {
    let p = variant("unknown", "vehicle.toml", |t| {
        t.replace("mass_kg", "mass_kgg")
    });
    let e = error_text(&p);
    assert!(e.contains("vehicle.toml") && e.contains("mass_kgg"), "{e}");
    let p = variant("syntax", "vehicle.toml", |t| {
        t.replace("[chassis]", "[chassis")
    });
    assert!(matches!(Vehicle::load(&p), Err(ModelError::Parse { .. })));
}

#[test]
fn non_monotone_map_axis_names_the_csv() {
    let p = variant("axis", "motor_max_torque.csv", |t| {
        t.replacen("449.38,170", "0,170", 1)
    });
    let e = error_text(&p);
    assert!(
        e.contains("motor_max_torque.csv") && e.contains("speed_rpm") && e.contains("increasing"),
        "{e}"
    );
}

#[test]
fn bad_map_value_names_row_and_column() {
    let p = variant("cell", "motor_efficiency.csv", |t| {
        let mut lines: Vec<String> = t.lines().map(str::to_string).collect();
        let row = lines.iter().position(|l| l.starts_with("1912.2")).unwrap();
        lines[row] = lines[row].replacen(",0.68400", ",1.68400", 1);
        lines.join("\n")
    });
    let e = error_text(&p);
    assert!(
        e.contains("motor_efficiency.csv") && e.contains("1.684") && e.contains("row"),
        "{e}"
    );
    let p = variant("nan", "battery.csv", |t| t.replace("271.2000", "abc"));
    let e = error_text(&p);
    assert!(
        e.contains("battery.csv") && e.contains("ocv_V") && e.contains("abc"),
        "{e}"
    );
}

#[test]
fn maps_must_cover_the_speed_range() {
    let p = variant("cover", "vehicle.toml", |t| {
        t.replace(
            "input_speed_max_rpm = 3500.0",
            "input_speed_max_rpm = 9000.0",
        )
    });
    let e = error_text(&p);
    assert!(e.contains("speed_rpm") && e.contains("cover"), "{e}");
}

#[test]
fn missing_map_file_is_an_io_error_naming_it() {
    let p = variant("missing", "vehicle.toml", |t| {
        t.replace("battery.csv", "nope.csv")
    });
    let e = error_text(&p);
    assert!(e.contains("nope.csv"), "{e}");
}

#[test]
fn embedded_profiles_are_the_files_in_the_tree_and_every_file_of_their_folders() {
    for name in hev_model::shipped::VEHICLES {
        let dir = Vehicle::default_path()
            .parent()
            .unwrap()
            .parent()
            .unwrap()
            .join(name);
        let embedded = Vehicle::shipped(name).unwrap();
        let on_disk = Vehicle::load(dir.join("vehicle.toml")).unwrap();
        assert_eq!(
            embedded.source().display().to_string(),
            format!("shipped:vehicles/{name}/vehicle.toml")
        );
        let (embedded, on_disk) = (
            embedded.with_source(PathBuf::new()),
            on_disk.with_source(PathBuf::new()),
        );
        assert_eq!(format!("{embedded:?}"), format!("{on_disk:?}"), "{name}");
        // A file added to the folder must be added to the embedded list too.
        for entry in fs::read_dir(&dir).unwrap() {
            let file = entry.unwrap().file_name().to_string_lossy().to_string();
            let rel = format!("vehicles/{name}/{file}");
            let shipped = hev_model::shipped::FILES.iter().find(|f| f.path == rel);
            let shipped = shipped.unwrap_or_else(|| panic!("{rel} is not embedded"));
            assert_eq!(shipped.text, fs::read_to_string(dir.join(&file)).unwrap());
        }
    }
}

#[test]
fn a_name_selects_a_shipped_profile_and_anything_else_is_a_path() {
    let thesis = Vehicle::open(Path::new("ioniq-hybrid-2020-thesis")).unwrap();
    assert!(thesis.source().to_string_lossy().starts_with("shipped:"));
    let e = Vehicle::open(Path::new("ioniq-hybrid-2021")).unwrap_err();
    assert!(e.to_string().contains("ioniq-hybrid-2021"), "{e}");
    let e = Vehicle::shipped("nope").unwrap_err().to_string();
    assert!(
        e.contains("ioniq-hybrid-2020-thesis"),
        "lists the shipped names: {e}"
    );
}

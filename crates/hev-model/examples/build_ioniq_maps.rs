//! Regenerates the shipped Ioniq maps in `data/vehicles/ioniq-hybrid-2020/` from `data/sources/`.
//!
//! `cargo run -p hev-model --example build_ioniq_maps [SOURCES_DIR OUT_DIR]`

use std::path::PathBuf;

fn main() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..");
    let args: Vec<String> = std::env::args().skip(1).collect();
    let (sources, out) = match args.as_slice() {
        [s, o] => (PathBuf::from(s), PathBuf::from(o)),
        [] => (
            root.join("data/sources"),
            root.join("data/vehicles/ioniq-hybrid-2020"),
        ),
        _ => {
            eprintln!("usage: build_ioniq_maps [SOURCES_DIR OUT_DIR]");
            std::process::exit(2);
        }
    };
    let files = hev_model::mapgen::build_ioniq_maps(&sources).unwrap_or_else(|e| {
        eprintln!("error: {e}");
        std::process::exit(1);
    });
    for (name, text) in files {
        let path = out.join(&name);
        let tmp = out.join(format!(".{name}.tmp"));
        std::fs::write(&tmp, text)
            .and_then(|_| std::fs::rename(&tmp, &path))
            .unwrap_or_else(|e| {
                eprintln!("error: {}: {e}", path.display());
                std::process::exit(1);
            });
        println!("wrote {}", path.display());
    }
    match hev_model::mapgen::prius_willans_check(&sources) {
        Ok(err) => println!(
            "Willans form vs ADVISOR Prius fuel table: max relative error {:.2} %",
            err * 100.0
        ),
        Err(e) => eprintln!("warning: Prius check failed: {e}"),
    }
    let e = hev_model::mapgen::ioniq_engine();
    println!(
        "engine: friction scale {:.4}, T0 1000/2500/4000 rpm = {:.1}/{:.1}/{:.1} Nm, efficiency at 2500 rpm/140 Nm = {:.3}, at 4000 rpm/147 Nm = {:.3}",
        e.friction_scale,
        e.friction_nm(1000.0),
        e.friction_nm(2500.0),
        e.friction_nm(4000.0),
        e.efficiency(2500.0, 140.0),
        e.efficiency(4000.0, 147.0)
    );
}

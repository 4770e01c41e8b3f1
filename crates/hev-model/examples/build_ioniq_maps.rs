//! Regenerates the shipped Ioniq maps from `data/sources/`: the real-car profile in
//! `data/vehicles/ioniq-hybrid-2020/` and the thesis profile in `data/vehicles/ioniq-hybrid-2020-thesis/`.
//!
//! `cargo run -p hev-model --features mapgen --example build_ioniq_maps [SOURCES_DIR REAL_DIR THESIS_DIR]`

use std::path::PathBuf;

fn main() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..");
    let args: Vec<String> = std::env::args().skip(1).collect();
    let (sources, real, thesis) = match args.as_slice() {
        [s, r, t] => (PathBuf::from(s), PathBuf::from(r), PathBuf::from(t)),
        [] => (
            root.join("data/sources"),
            root.join("data/vehicles/ioniq-hybrid-2020"),
            root.join("data/vehicles/ioniq-hybrid-2020-thesis"),
        ),
        _ => {
            eprintln!("usage: build_ioniq_maps [SOURCES_DIR REAL_DIR THESIS_DIR]");
            std::process::exit(2);
        }
    };
    let built = |r: Result<Vec<(String, String)>, String>| {
        r.unwrap_or_else(|e| {
            eprintln!("error: {e}");
            std::process::exit(1);
        })
    };
    let real_files = built(hev_model::mapgen::build_ioniq_real_maps(&sources));
    let thesis_files = built(hev_model::mapgen::build_ioniq_maps(&sources));
    let jobs = real_files
        .into_iter()
        .map(|f| (real.clone(), f))
        .chain(thesis_files.into_iter().map(|f| (thesis.clone(), f)));
    for (out, (name, text)) in jobs {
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
    let params = hev_model::mapgen::co2mpas_na_params(
        &sources.join("co2mpas/co2mpas_fmep_default_params.csv"),
    )
    .and_then(|p| hev_model::mapgen::FmepEngine::kappa(&p));
    if let Ok(k) = params {
        println!(
            "real engine: idle fuel {:.4} g/s at 1000 rpm, friction {:.1} Nm; efficiency at 2500 rpm/130 Nm = {:.3}; \
             marginal efficiency 2000 rpm at 20/60/120 Nm = {:.3}/{:.3}/{:.3}",
            k.fuel_g_s(1000.0, 0.0),
            k.friction_nm(1000.0),
            k.efficiency(2500.0, 130.0),
            k.marginal_efficiency(2000.0, 20.0),
            k.marginal_efficiency(2000.0, 60.0),
            k.marginal_efficiency(2000.0, 120.0)
        );
    }
    let e = hev_model::mapgen::ioniq_engine();
    println!(
        "thesis engine: friction scale {:.4}, T0 1000/2500/4000 rpm = {:.1}/{:.1}/{:.1} Nm, efficiency at 2500 rpm/140 Nm = {:.3}, at 4000 rpm/147 Nm = {:.3}",
        e.friction_scale,
        e.friction_nm(1000.0),
        e.friction_nm(2500.0),
        e.friction_nm(4000.0),
        e.efficiency(2500.0, 140.0),
        e.efficiency(4000.0, 147.0)
    );
}

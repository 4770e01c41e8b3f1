//! `hevmpc data`: the files shipped inside the binary, listed or written out for editing.

use std::path::Path;

use anyhow::{bail, Context};
use recording::atomic;

use crate::args::{DataAction, DataArgs};

/// Every shipped file: (path under the data folder, text).
fn shipped_files() -> Vec<(&'static str, &'static str)> {
    hev_model::shipped::FILES
        .iter()
        .map(|f| (f.path, f.text))
        .chain([
            ("controllers/rule-based.toml", ems::rule_based::SHIPPED_TOML),
            (canbus::SHIPPED_DBC_PATH, canbus::SHIPPED_DBC),
        ])
        .collect()
}

pub fn run(a: &DataArgs) -> anyhow::Result<()> {
    match &a.action {
        DataAction::List => {
            for (path, text) in shipped_files() {
                println!("{path:<52} {:>7} bytes", text.len());
            }
            Ok(())
        }
        DataAction::Export { dir, force } => export(dir, *force),
    }
}

fn export(dir: &Path, force: bool) -> anyhow::Result<()> {
    let files = shipped_files();
    if !force {
        let existing: Vec<_> = files
            .iter()
            .map(|(p, _)| dir.join(p))
            .filter(|p| p.exists())
            .collect();
        if let Some(first) = existing.first() {
            bail!(
                "{}: exists ({} of the {} files do); pass --force to replace them",
                first.display(),
                existing.len(),
                files.len()
            );
        }
    }
    for (path, text) in &files {
        let target = dir.join(path);
        if let Some(parent) = target.parent() {
            std::fs::create_dir_all(parent)
                .with_context(|| format!("cannot create directory {}", parent.display()))?;
        }
        atomic::write_text(&target, text)?;
    }
    println!(
        "wrote {} files to {}; use --vehicle {} or --rule-based {}",
        files.len(),
        dir.display(),
        dir.join("vehicles/ioniq-hybrid-2020/vehicle.toml")
            .display(),
        dir.join("controllers/rule-based.toml").display()
    );
    Ok(())
}

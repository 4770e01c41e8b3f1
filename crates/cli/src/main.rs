//! `hevmpc`: the command-line front end of the predictive energy manager. This file only
//! dispatches: flags are in [`args`], their resolution in [`settings`], each subcommand in
//! [`commands`].

mod alloc_count;
mod args;
mod bench;
mod commands;
mod controllers;
#[cfg(test)]
mod fuzz;
mod live;
mod live_can;
mod live_warnings;
mod plot;
mod route_files;
mod scheduling;
mod settings;
mod socketcan;
mod step_timing;
mod sweep;

#[global_allocator]
static ALLOCATOR: alloc_count::CountingAllocator = alloc_count::CountingAllocator;

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::Parser;
use recording::atomic;

use args::{Cli, Command, DataAction, ModelArgs};

/// The files a command reads and the files it writes (flag, path), for [`atomic::check_outputs`].
fn files_of(c: &Command) -> (Vec<&Path>, Vec<(&'static str, &Path)>) {
    fn opt<'a>(flag: &'static str, p: &'a Option<PathBuf>) -> Option<(&'static str, &'a Path)> {
        p.as_deref().map(|p| (flag, p))
    }
    fn model_in(m: &ModelArgs) -> impl Iterator<Item = &Path> {
        m.vehicle
            .as_deref()
            .into_iter()
            .chain(m.rule_based.as_deref())
    }
    match c {
        Command::Route(a) => (
            [&a.csv, &a.cycle, &a.gpx, &a.can_log, &a.bus.dbc]
                .into_iter()
                .filter_map(|p| p.as_deref())
                .collect(),
            vec![("-o", a.output.as_path())],
        ),
        Command::Replay(a) => (
            std::iter::once(a.route.as_path())
                .chain(model_in(&a.run.model))
                .chain(a.bus.dbc.as_deref())
                .collect(),
            [
                opt("-o", &a.output),
                opt("--json", &a.json),
                opt("--can-log", &a.can_log),
            ]
            .into_iter()
            .flatten()
            .collect(),
        ),
        Command::Compare(a) => (
            std::iter::once(a.route.as_path())
                .chain(model_in(&a.run.model))
                .collect(),
            [
                opt("--json", &a.json),
                opt("--csv", &a.csv),
                opt("--markdown", &a.markdown),
            ]
            .into_iter()
            .flatten()
            .collect(),
        ),
        Command::Bench(a) => (
            a.route
                .as_deref()
                .into_iter()
                .chain(model_in(&a.run.model))
                .collect(),
            opt("--json", &a.json).into_iter().collect(),
        ),
        Command::Run(a) => (
            a.speed_from
                .as_deref()
                .into_iter()
                .chain(model_in(&a.model))
                .chain(a.can.dbc.as_deref())
                .chain(a.can.can_in.as_deref().filter(|p| *p != "-").map(Path::new))
                .collect(),
            [
                opt("--record", &a.record),
                opt("--commands", &a.can.commands),
                a.can
                    .can_out
                    .as_deref()
                    .filter(|p| *p != "-")
                    .map(|p| ("--can-out", Path::new(p))),
            ]
            .into_iter()
            .flatten()
            .collect(),
        ),
        Command::Plot(a) => (
            std::iter::once(a.trace.as_path())
                .chain(a.vehicle.as_deref())
                .collect(),
            vec![("-o", a.output.as_path())],
        ),
        Command::Demo(_) | Command::Sweep(_) => (Vec::new(), Vec::new()),
        Command::Data(a) => match &a.action {
            DataAction::Export { .. } | DataAction::List => (Vec::new(), Vec::new()),
        },
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    if !matches!(cli.command, Command::Run(_)) {
        // Printing into a closed pipe (`hevmpc replay … | head`) ends the program quietly, as
        // other Unix tools do, instead of panicking. The live loop keeps SIGPIPE ignored and
        // ends on the write error it gets.
        // SAFETY: setting a signal's disposition to the default, before any thread starts.
        unsafe {
            libc::signal(libc::SIGPIPE, libc::SIG_DFL);
        }
    }
    if let Err(e) = atomic::clean_up_on_signals() {
        eprintln!("warning: {e:#}");
    }
    let (inputs, outputs) = files_of(&cli.command);
    if let Err(e) = atomic::check_outputs(&inputs, &outputs) {
        eprintln!("error: {e:#}");
        return ExitCode::from(2);
    }
    let r = match &cli.command {
        Command::Route(a) => commands::route::run(a),
        Command::Replay(a) => commands::replay::run(a),
        Command::Compare(a) => commands::compare::run(a),
        Command::Demo(a) => commands::demo::run(a),
        Command::Sweep(a) => commands::sweep::run(a),
        Command::Bench(a) => commands::bench::run(a),
        Command::Run(a) => commands::run::run(a),
        Command::Plot(a) => commands::plot::run(a),
        Command::Data(a) => commands::data::run(a),
    };
    match r {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

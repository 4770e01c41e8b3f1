//! `hevmpc plot`: a replay trace as a picture.

use crate::args::PlotArgs;
use crate::settings;

pub fn run(a: &PlotArgs) -> anyhow::Result<()> {
    let vehicle = settings::vehicle(a.vehicle.as_deref())?;
    crate::plot::plot(&a.trace, &a.output, &vehicle)?;
    println!("wrote {}", a.output.display());
    Ok(())
}

//! `hevmpc`: the command-line front end of the predictive energy manager.

fn main() {
    println!("hevmpc {}", env!("CARGO_PKG_VERSION"));
}

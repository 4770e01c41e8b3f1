//! Holder crate for the workspace's criterion benchmarks (`cargo bench -p hevmpc-benches`).

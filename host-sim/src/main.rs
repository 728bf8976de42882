//! Closed-loop simulator (truth models, wire-level sensor models, scenarios).
//!
//! Until the simulator lands, the filter's synthetic run is
//! `cargo run --release -p ekf-core --example synthetic`.

fn main() {
    eprintln!(
        "host-sim: the closed-loop simulator is not built yet; run\n  cargo run --release -p ekf-core --example synthetic"
    );
    std::process::exit(2);
}

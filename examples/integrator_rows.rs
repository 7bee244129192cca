//! The integrator rows of `mirror bench` alone (the README's bench-integrators block, for a
//! quick look between full runs): `cargo run --release --example integrator_rows [REPEATS]`.
use std::fmt::Write;

fn main() {
    let reps = std::env::args()
        .nth(1)
        .map(|s| s.parse().expect("REPEATS: a count"))
        .unwrap_or(7);
    let mut report = mirror::bench::BenchReport::placeholder();
    report.integrators = mirror::bench::integrators_only(reps).expect("integrator rows");
    let mut out = String::new();
    for (name, block) in report.markdown_blocks("") {
        if name == "bench-integrators" {
            let _ = writeln!(out, "{block}");
        }
    }
    print!("{out}");
}

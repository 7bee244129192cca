//! Generates `$OUT_DIR/mirror_devices.rs` from the device specs. Paths are relative to this
//! crate's root (build scripts run there). The Builder prints `cargo:rerun-if-changed` for
//! each spec and writes the file only when its content changes.
fn main() {
    let built = mirror_codegen::Builder::new()
        .device("devices/my_mirror.toml")
        .compile();
    if let Err(e) = built {
        // One `file:line:col: error: … (key …)` line per problem, as `mirror check` prints
        // them, instead of a panic's backtrace.
        for line in e.to_string().lines() {
            eprintln!("{line}");
            println!("cargo:warning={line}");
        }
        std::process::exit(1);
    }
}

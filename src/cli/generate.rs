//! `mirror generate`: the specialised Rust module of a device.

use std::path::PathBuf;

use clap::Args;
use mirror::codegen::{derive_for, emit_module, ModuleOptions};
use mirror::symbolic::FloatTy;

use super::device::load_source;
use super::{write_output, CliError, DeviceArgs};

/// Arguments of `mirror generate`.
#[derive(Args, Debug)]
pub struct GenerateArgs {
    #[command(flatten)]
    device: DeviceArgs,
    /// Output file (replaced atomically; written through if a FIFO or device); stdout when absent.
    #[arg(short, long, value_name = "FILE")]
    output: Option<PathBuf>,
    /// Use libm (through the runtime) instead of std float methods.
    #[arg(long)]
    no_std: bool,
    /// Emit f32 code (series branches re-derived for f32 roundoff).
    #[arg(long)]
    f32: bool,
    /// Leave out the exact derivatives (`plant_jacobian`, `control_gradient`): a smaller
    /// module whose `Plant::jacobian` and `Controller::gradient` return `None`.
    #[arg(long)]
    no_derivatives: bool,
}

/// Runs `mirror generate`.
pub fn run(args: &GenerateArgs) -> Result<i32, CliError> {
    let src = load_source(&args.device)?;
    let opts = ModuleOptions {
        float: if args.f32 { FloatTy::F32 } else { FloatTy::F64 },
        no_std: args.no_std,
        derivatives: !args.no_derivatives,
        ..ModuleOptions::default()
    };
    let design = derive_for(&src.spec, &opts)
        .map_err(|es| CliError::diagnosed(es.iter().map(|e| e.diagnostic(&src.label)).collect()))?;
    let failures = design.failure_errors();
    if !failures.is_empty() {
        return Err(CliError::diagnosed(
            failures.iter().map(|e| e.diagnostic(&src.label)).collect(),
        ));
    }
    super::device::print_warnings(&src.label, &design);
    let code =
        emit_module(&design, &opts).map_err(|e| CliError::failed(vec![e.render(&src.label)]))?;
    match &args.output {
        None => out!("{code}"),
        Some(p) => {
            write_output(p, code.as_bytes(), &args.device.inputs())?;
            eprintln!("wrote {}", p.display());
        }
    }
    Ok(0)
}

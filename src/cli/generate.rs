//! `mirror generate`: the specialised Rust module of a device, or its C99 header and source.

use std::path::PathBuf;

use clap::{Args, ValueEnum};
use mirror::codegen::{derive_for, emit_c_module, emit_module, ModuleOptions};
use mirror::symbolic::FloatTy;

use super::device::load_source;
use super::{write_output, CliError, DeviceArgs};

/// The language of the generated code.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum, Default)]
pub enum Lang {
    /// A Rust module (for `include!` or a file of its own).
    #[default]
    Rust,
    /// C99: a header `<name>.h` and a source (with -o FILE.c, FILE.c and the header beside
    /// it; on stdout, the header then the source).
    C,
}

/// Arguments of `mirror generate`.
#[derive(Args, Debug)]
pub struct GenerateArgs {
    #[command(flatten)]
    device: DeviceArgs,
    /// Output file (replaced atomically; written through if a FIFO or device); stdout when absent.
    #[arg(short, long, value_name = "FILE")]
    output: Option<PathBuf>,
    /// The language: a Rust module, or C99 (header and source; --no-std does not apply).
    #[arg(long, value_enum, default_value_t = Lang::Rust)]
    lang: Lang,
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
    if args.lang == Lang::C {
        return write_c(args, &design, opts.float);
    }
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

/// Writes the C header and source: FILE.c and `<name>.h` beside it, or both on stdout.
fn write_c(
    args: &GenerateArgs,
    design: &mirror::codegen::Design,
    float: FloatTy,
) -> Result<i32, CliError> {
    let c = emit_c_module(design, float, !args.no_derivatives);
    match &args.output {
        None => {
            out!("/* ---- {} ---- */\n{}", c.header_name, c.header);
            out!("/* ---- {}.c ---- */\n{}", design.spec.name, c.source);
        }
        Some(p) => {
            let header = p.with_file_name(&c.header_name);
            write_output(&header, c.header.as_bytes(), &args.device.inputs())?;
            write_output(p, c.source.as_bytes(), &args.device.inputs())?;
            eprintln!("wrote {} and {}", header.display(), p.display());
        }
    }
    Ok(0)
}

//! `mirror generate`: the specialised Rust module of a device.

use std::io::Write as _;
use std::path::{Path, PathBuf};

use clap::Args;
use mirror::codegen::{derive_for, emit_module, ModuleOptions};
use mirror::symbolic::FloatTy;

use super::device::load_source;
use super::{CliError, DeviceArgs};

/// Arguments of `mirror generate`.
#[derive(Args, Debug)]
pub struct GenerateArgs {
    #[command(flatten)]
    device: DeviceArgs,
    /// Output file (written atomically); stdout when absent.
    #[arg(short, long, value_name = "FILE")]
    output: Option<PathBuf>,
    /// Use libm (through the runtime) instead of std float methods.
    #[arg(long)]
    no_std: bool,
    /// Emit f32 code (series branches re-derived for f32 roundoff).
    #[arg(long)]
    f32: bool,
}

/// Writes `data` to `path` through a temporary file in the same folder and a rename.
fn write_atomic(path: &Path, data: &[u8]) -> std::io::Result<()> {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "out".into());
    let tmp = dir.join(format!(".{name}.tmp{}", std::process::id()));
    let res = (|| {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(data)?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    if res.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    res
}

/// Runs `mirror generate`.
pub fn run(args: &GenerateArgs) -> Result<i32, CliError> {
    let src = load_source(args.device.file.as_deref(), args.device.device.as_deref())?;
    let opts = ModuleOptions {
        float: if args.f32 { FloatTy::F32 } else { FloatTy::F64 },
        no_std: args.no_std,
        ..ModuleOptions::default()
    };
    let design = derive_for(&src.spec, &opts)
        .map_err(|es| CliError::inputs(es.iter().map(|e| e.render(&src.label)).collect()))?;
    let failures = design.failure_errors();
    if !failures.is_empty() {
        return Err(CliError::inputs(
            failures.iter().map(|e| e.render(&src.label)).collect(),
        ));
    }
    super::device::print_warnings(&src.label, &design);
    let code =
        emit_module(&design, &opts).map_err(|e| CliError::failed(vec![e.render(&src.label)]))?;
    match &args.output {
        None => print!("{code}"),
        Some(p) => {
            write_atomic(p, code.as_bytes()).map_err(|e| {
                CliError::failed(vec![format!("{}: error: cannot write: {e}", p.display())])
            })?;
            eprintln!("wrote {}", p.display());
        }
    }
    Ok(0)
}

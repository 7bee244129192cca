//! `mirror explain`: the derivation of a device's law in named steps, as formulas.

use clap::Args;

use super::device::load;
use super::{CliError, DeviceArgs};

/// Arguments of `mirror explain`.
#[derive(Args, Debug)]
pub struct ExplainArgs {
    #[command(flatten)]
    device: DeviceArgs,
}

/// Runs `mirror explain`.
pub fn run(args: &ExplainArgs) -> Result<i32, CliError> {
    let dev = load(&args.device)?;
    let text = mirror::codegen::explain(&dev.design)
        .map_err(|es| CliError::inputs(es.iter().map(|e| e.render(&dev.label)).collect()))?;
    out!("{text}");
    Ok(0)
}

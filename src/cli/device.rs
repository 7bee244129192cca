//! Loading a device: a TOML file (interpreted) or a built-in device (compiled into the binary).

use std::path::Path;

use mirror::analyze::{InterpretedFamily, InterpretedStatics};
use mirror::codegen::InterpretedDevice;
use mirror::codegen::{
    builtin_devices, derive, load_spec, parse_spec, Design, DeviceSpec, SpecLoadError,
};
use mirror::runtime::{
    ControlGradient, ControlOutput, Controller, LoopController, LoopGradient, Plant, PlantJacobian,
    Static,
};

use super::{CliError, DeviceArgs};

/// How the device's plant, controller and γ family are evaluated.
pub enum Backend {
    /// The design's programs run in the evaluator.
    Interpreted(Box<InterpretedDevice>),
    /// The built-in device's code, generated at build time and compiled into the binary.
    Compiled {
        /// The device (`mirror::builtin::<name>::Device`).
        device: Box<mirror::builtin::Builtin>,
        /// Its γ family.
        family: fn(f64) -> [f64; 4],
    },
}

/// The compiled built-in device `name`, if there is one.
fn compiled(name: &str) -> Option<Backend> {
    let b = mirror::builtin::get(name)?;
    Some(Backend::Compiled {
        device: Box::new(b),
        family: b.gamma_family,
    })
}

/// A loaded, derived device with its evaluation backend.
pub struct Loaded {
    /// Name used in messages: the file path or `builtin:<name>`.
    pub label: String,
    /// The derived design.
    pub design: Design,
    /// The evaluation backend.
    pub backend: Backend,
}

impl Loaded {
    /// "compiled" or "interpreted".
    pub fn backend_name(&self) -> &'static str {
        match self.backend {
            Backend::Interpreted(_) => "interpreted",
            Backend::Compiled { .. } => "compiled",
        }
    }

    /// [γ, γ′, γ″, γ‴] at θ.
    pub fn gamma_family(&self, theta: f64) -> [f64; 4] {
        match &self.backend {
            Backend::Interpreted(d) => d.gamma_family(theta),
            Backend::Compiled { family, .. } => family(theta),
        }
    }

    /// A thread-safe γ family for the static analyses (compiled, or a pool of evaluators).
    pub fn family(&self) -> Box<dyn Fn(f64) -> [f64; 4] + Sync + '_> {
        match &self.backend {
            Backend::Compiled { family, .. } => Box::new(*family),
            Backend::Interpreted(_) => {
                let fam = InterpretedFamily::new(&self.design);
                Box::new(move |t| fam.eval(t))
            }
        }
    }

    /// The statics of the design ([`mirror::analyze::Statics`]): always the interpreted
    /// statics program, derived from the actuator stage (compiled modules do not carry it).
    pub fn statics(&self) -> Box<dyn Fn(f64, f64) -> [f64; 4] + Sync + '_> {
        let st = InterpretedStatics::new(&self.design);
        Box::new(move |t, vb| st.eval(t, vb))
    }

    /// The device as a figure title names it: `name (law law)`.
    pub fn figure_label(&self) -> String {
        format!("{} ({} law)", self.design.spec.name, self.design.law)
    }

    /// The operating range [θ_min, θ_max] in rad.
    pub fn theta_range(&self) -> [f64; 2] {
        [self.design.params.theta_min, self.design.params.theta_max]
    }
}

impl Plant for Loaded {
    fn rhs(&self, x: &[f64; 3], v_sp: f64) -> [f64; 3] {
        match &self.backend {
            Backend::Interpreted(d) => d.rhs(x, v_sp),
            Backend::Compiled { device, .. } => device.rhs(x, v_sp),
        }
    }

    fn bias(&self) -> f64 {
        match &self.backend {
            Backend::Interpreted(d) => d.bias(),
            Backend::Compiled { device, .. } => device.bias(),
        }
    }

    fn jacobian(&self, x: &[f64; 3], v_sp: f64) -> Option<PlantJacobian> {
        match &self.backend {
            Backend::Interpreted(d) => d.jacobian(x, v_sp),
            Backend::Compiled { device, .. } => device.jacobian(x, v_sp),
        }
    }
}

impl Controller for Loaded {
    fn control(&self, x: &[f64; 3], yd: &[f64; 4]) -> ControlOutput {
        match &self.backend {
            Backend::Interpreted(d) => Controller::control(&**d, x, yd),
            Backend::Compiled { device, .. } => Controller::control(&**device, x, yd),
        }
    }

    fn kappa(&self) -> [f64; 3] {
        match &self.backend {
            Backend::Interpreted(d) => Controller::kappa(&**d),
            Backend::Compiled { device, .. } => Controller::kappa(&**device),
        }
    }

    fn gradient(&self, x: &[f64; 3], yd: &[f64; 4]) -> Option<ControlGradient> {
        match &self.backend {
            Backend::Interpreted(d) => Controller::gradient(&**d, x, yd),
            Backend::Compiled { device, .. } => Controller::gradient(&**device, x, yd),
        }
    }
}

impl LoopController for Loaded {
    fn states(&self) -> usize {
        match &self.backend {
            Backend::Interpreted(d) => d.states(),
            Backend::Compiled { .. } => 0,
        }
    }

    fn state_name(&self, i: usize) -> &str {
        match &self.backend {
            Backend::Interpreted(d) => d.state_name(i),
            Backend::Compiled { .. } => "",
        }
    }

    fn initial_state(&self, xc: &mut [f64]) {
        if let Backend::Interpreted(d) = &self.backend {
            d.initial_state(xc)
        }
    }

    fn state_scale(&self, i: usize) -> f64 {
        match &self.backend {
            Backend::Interpreted(d) => d.state_scale(i),
            Backend::Compiled { .. } => 1.0,
        }
    }

    fn control(&self, xc: &[f64], x: &[f64; 3], yd: &[f64; 4]) -> ControlOutput {
        match &self.backend {
            Backend::Interpreted(d) => LoopController::control(&**d, xc, x, yd),
            Backend::Compiled { device, .. } => Controller::control(&**device, x, yd),
        }
    }

    fn state_derivative(&self, xc: &[f64], x: &[f64; 3], yd: &[f64; 4], dxc: &mut [f64]) {
        if let Backend::Interpreted(d) = &self.backend {
            d.state_derivative(xc, x, yd, dxc)
        }
    }

    fn kappa(&self) -> [f64; 3] {
        Controller::kappa(self)
    }

    /// The interpreted design's exact partials (with internal states too); a compiled
    /// device's from its module's `control_gradient`, as its `Controller` gives them.
    fn gradient(&self, xc: &[f64], x: &[f64; 3], yd: &[f64; 4], out: &mut LoopGradient) -> bool {
        match &self.backend {
            Backend::Interpreted(d) => LoopController::gradient(&**d, xc, x, yd, out),
            Backend::Compiled { device, .. } => {
                LoopController::gradient(&Static(&**device), xc, x, yd, out)
            }
        }
    }
}

/// The names of the built-in devices.
pub fn builtin_names() -> Vec<&'static str> {
    mirror::builtin::names().collect()
}

/// A parsed spec: its label for messages, the spec, and the built-in name if it is one.
pub struct SourceSpec {
    /// The file path or `builtin:<name>`.
    pub label: String,
    /// The parsed spec.
    pub spec: DeviceSpec,
    /// The built-in device's name, when no file was given.
    pub builtin: Option<&'static str>,
}

/// Parses the device file if given, else the built-in device (default: the first,
/// rectangular), with the control law `--law` if given.
pub fn load_source(args: &DeviceArgs) -> Result<SourceSpec, CliError> {
    let mut src = load_spec_source(args.file.as_deref(), args.device.as_deref())?;
    if let Some(name) = &args.law {
        let law = mirror::codegen::law(name).ok_or_else(|| {
            let names: Vec<&str> = mirror::codegen::laws().iter().map(|l| l.name()).collect();
            CliError::input(format!(
                "error: unknown control law `{name}` for --law (laws: {}; `mirror laws` describes them)",
                names.join(", ")
            ))
        })?;
        let c = &mut src.spec.controller;
        if law.name() == "barrier_backstepping" && c.sigma.is_none() && c.c.is_none() {
            return Err(CliError::input(format!(
                "{}: error: --law barrier_backstepping needs `sigma = [σ1, σ2]` or `c = [c1, c2, c3]` in [controller]",
                src.label
            )));
        }
        if c.law != law.name() {
            // The compiled built-in carries its spec's law; another law is interpreted.
            c.law = law.name();
            src.builtin = None;
        }
    }
    if let Some(kind) = &args.observer {
        use mirror::codegen::spec::{Measurement, Observer, ObserverKind};
        let kind = ObserverKind::ALL
            .iter()
            .find(|(n, _)| *n == kind.as_str())
            .map(|(_, k)| *k)
            .ok_or_else(|| {
                CliError::input(format!(
                    "error: unknown observer kind `{kind}` for --observer (kinds: high_gain, extended_state)"
                ))
            })?;
        if let Some(hz) = args.observer_bandwidth_hz {
            let max = mirror::codegen::plausible::MAX_PLAUSIBLE_SAMPLE_RATE;
            if !(hz.is_finite() && hz > 0.0 && hz <= max) {
                return Err(CliError::input(format!(
                    "error: --observer-bandwidth-hz must be finite, > 0 and at most {max:e} Hz \
                     (no sampled observer runs faster), found {hz:e}"
                )));
            }
        }
        src.spec.observer = Some(Observer {
            kind,
            bandwidth_hz: args.observer_bandwidth_hz,
        });
        src.spec.measurement = Measurement {
            states: [true, false, true],
            noise: src.spec.measurement.noise,
        };
        // The compiled built-in has no observer: the design is interpreted.
        src.builtin = None;
    }
    Ok(src)
}

/// Makes `src` a design for sampling at `rate_hz` (the drive's zero-order-hold correction at
/// that rate) when that is not the rate its spec declares; `None` keeps the spec's. The
/// compiled built-ins carry their spec's rate, so another rate is interpreted.
pub fn design_for_rate(src: &mut SourceSpec, rate_hz: Option<f64>) {
    if let Some(r) = rate_hz {
        if src.spec.controller.sample_rate_hz != Some(r) {
            src.spec.controller.sample_rate_hz = Some(r);
            src.builtin = None;
        }
    }
}

fn load_spec_source(file: Option<&Path>, name: Option<&str>) -> Result<SourceSpec, CliError> {
    let (label, spec, builtin) = match file {
        Some(path) => {
            let label = path.display().to_string();
            let spec = load_spec(path).map_err(|e| match e {
                SpecLoadError::Io { source, .. } => {
                    CliError::input(format!("{label}: error: cannot read device spec: {source}"))
                }
                SpecLoadError::Invalid { errors, .. } => {
                    CliError::diagnosed(errors.iter().map(|e| e.diagnostic(&label)).collect())
                }
            })?;
            (label, spec, None)
        }
        None => {
            let builtins = builtin_devices();
            let (n, src) = match name {
                None => builtins[0],
                Some(n) => *builtins.iter().find(|(b, _)| *b == n).ok_or_else(|| {
                    CliError::input(format!(
                        "error: unknown built-in device `{n}` (built-in devices: {})",
                        builtin_names().join(", ")
                    ))
                })?,
            };
            let label = format!("builtin:{n}");
            let spec = parse_spec(src).map_err(|es| {
                CliError::diagnosed(es.iter().map(|e| e.diagnostic(&label)).collect())
            })?;
            (label, spec, Some(n))
        }
    };
    Ok(SourceSpec {
        label,
        spec,
        builtin,
    })
}

/// Loads and derives `file` if given, else the built-in device `name`; built-in devices use
/// their compiled code, files the interpreter.
/// Like [`load_unchecked`], but a design whose checks fail is bad input (exit 2), reported
/// one line per failed check at the spec key it concerns.
pub fn load(args: &DeviceArgs) -> Result<Loaded, CliError> {
    load_from(load_source(args)?)
}

/// Derives a loaded spec source, requiring its checks to pass (warnings printed), as [`load`].
pub fn load_from(src: SourceSpec) -> Result<Loaded, CliError> {
    let dev = derive_source(src)?;
    let fails = dev.design.failure_errors();
    if fails.is_empty() {
        print_warnings(&dev.label, &dev.design);
        Ok(dev)
    } else {
        Err(CliError::diagnosed(
            fails.iter().map(|e| e.diagnostic(&dev.label)).collect(),
        ))
    }
}

/// Parses and derives a device (a file, or a built-in), without requiring its checks to pass.
pub fn load_unchecked(args: &DeviceArgs) -> Result<Loaded, CliError> {
    derive_source(load_source(args)?)
}

/// Derives a spec source (a built-in keeps its compiled code), without requiring its checks
/// to pass.
fn derive_source(src: SourceSpec) -> Result<Loaded, CliError> {
    let SourceSpec {
        label,
        spec,
        builtin,
    } = src;
    let design = derive(&spec)
        .map_err(|es| CliError::diagnosed(es.iter().map(|e| e.diagnostic(&label)).collect()))?;
    let backend = builtin
        .and_then(compiled)
        .unwrap_or_else(|| Backend::Interpreted(Box::new(InterpretedDevice::new(&design))));
    Ok(Loaded {
        label,
        design,
        backend,
    })
}

/// Prints the design's warnings (unused names), one line each on stderr.
pub fn print_warnings(label: &str, design: &Design) {
    for w in design.warnings() {
        eprintln!("{}", w.render_warning(label));
    }
}

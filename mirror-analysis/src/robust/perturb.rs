//! Perturbed plants: the nominal spec with its plant parameters scaled.

use mirror_codegen::spec::{C0Spec, DeviceSpec, ExprSource};

use super::NPARAMS;

/// Multiplicative factors on [`PARAMS`](super::PARAMS) (1 = nominal).
pub type Factors = [f64; NPARAMS];

/// A copy of `spec` with the plant parameters scaled by `f` (see [`PARAMS`](super::PARAMS)).
///
/// k is scaled at fixed J and b (ω_n = √(k/J) and ζ = b/(2Jω_n) follow); ζ is scaled through b;
/// C0 is scaled directly (a value, or the expression wrapped as `(expr) * f`); `d` scales the
/// geometry value `d`, which changes γ and, through a C0 expression, C0. Fails when `d` is to
/// be changed and the device has no geometry parameter `d`.
pub fn perturbed_spec(spec: &DeviceSpec, f: &Factors) -> Result<DeviceSpec, String> {
    let mut s = spec.clone();
    let [fk, fc0, fcp, fr, fzeta, fd] = *f;
    let m = &mut s.mechanics;
    m.k *= fk;
    m.b *= fzeta;
    m.omega_n = (m.k / m.j).sqrt();
    m.zeta = m.b / (2.0 * m.j * m.omega_n);
    s.electrical.cp *= fcp;
    s.electrical.r *= fr;
    if fd != 1.0 {
        let g = s
            .geometry
            .iter_mut()
            .find(|g| g.name == "d")
            .ok_or_else(|| {
                format!(
                    "device `{}` has no geometry parameter `d` to perturb",
                    spec.name
                )
            })?;
        g.value *= fd;
    }
    if fc0 != 1.0 {
        s.capacitance.c0 = match &s.capacitance.c0 {
            C0Spec::Value(v) => C0Spec::Value(v * fc0),
            C0Spec::Expr(src) => C0Spec::Expr(ExprSource::new(
                format!("({}) * {:?}", src.text, fc0),
                src.key.clone(),
                src.origin,
            )),
        };
    }
    Ok(s)
}

/// Whether a device spec has a geometry parameter `d` (needed for `d` perturbations).
pub fn has_gap(spec: &DeviceSpec) -> bool {
    spec.geometry_value("d").is_some()
}

//! The `[uncertainty]` table (the `adaptive_barrier` law's parameter box) and the
//! `[controller] adaptation` frequencies.

use super::*;

/// The bound on one uncertain parameter, as written.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ParamBound {
    /// `k = 0.3`: the nominal value ±30 %.
    Relative(f64),
    /// `k = [lo, hi]`: an absolute interval in the parameter's SI unit.
    Absolute([f64; 2]),
}

impl ParamBound {
    /// The interval as factors on `nominal`: [lo/nominal, hi/nominal].
    pub fn factors(self, nominal: f64) -> [f64; 2] {
        match self {
            ParamBound::Relative(t) => [1.0 - t, 1.0 + t],
            ParamBound::Absolute([lo, hi]) => [lo / nominal, hi / nominal],
        }
    }
}

/// Parameters the `[uncertainty]` table takes, in [`Uncertainty::bounds`] order.
pub const UNCERTAIN_PARAMS: [&str; 4] = ["k", "c0", "b", "j"];

/// The relative bound on k, C0 and b when a spec with the `adaptive_barrier` law has no
/// `[uncertainty]` table (J is then taken as known).
pub const DEFAULT_RELATIVE_UNCERTAINTY: f64 = 0.3;

/// The `[uncertainty]` table: the box of the plant parameters that the adaptive law's
/// estimates are confined to (a parameter absent from the table is known exactly).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Uncertainty {
    /// Bounds on k, C0, b, J ([`UNCERTAIN_PARAMS`] order); `None` is known exactly.
    pub bounds: [Option<ParamBound>; 4],
    /// Whether the table was written (false: the default box).
    pub given: bool,
}

impl Default for Uncertainty {
    fn default() -> Self {
        let r = Some(ParamBound::Relative(DEFAULT_RELATIVE_UNCERTAINTY));
        Uncertainty {
            bounds: [r, r, r, None],
            given: false,
        }
    }
}

impl Cx<'_> {
    /// `[uncertainty]`: `k`, `c0`, `b`, `j`, each a relative bound in [0, 1) or an absolute
    /// `[lo, hi]` with 0 ≤ lo ≤ hi (lo > 0 for k, C0 and J).
    pub(super) fn uncertainty(&mut self, t: &Tbl<'_>) -> Option<Uncertainty> {
        self.unknown_keys(t, &UNCERTAIN_PARAMS);
        let mut bounds = [None; 4];
        let mut ok = true;
        for (i, name) in UNCERTAIN_PARAMS.iter().enumerate() {
            let Some((k, n)) = t.get(name) else { continue };
            let path = t.key_path(name);
            let span = node_span(k, n);
            let positive = *name != "b";
            match &n.value {
                Raw::Array(_) => match self.array::<2>(t, name, Bound::NonNegative, None) {
                    Some(Some([lo, hi])) => {
                        if lo > hi {
                            self.err(
                                &path,
                                span,
                                format!("`{path}` = [{lo:e}, {hi:e}]: the lower bound must not exceed the upper"),
                            );
                            ok = false;
                        } else if positive && lo <= 0.0 {
                            self.err(
                                &path,
                                span,
                                format!("`{path}` = [{lo:e}, {hi:e}]: the lower bound must be > 0 (a physical {name} is positive)"),
                            );
                            ok = false;
                        } else {
                            bounds[i] = Some(ParamBound::Absolute([lo, hi]));
                        }
                    }
                    _ => ok = false,
                },
                _ => match self.as_number(&path, k, n, Bound::NonNegative) {
                    Some(v) if v >= 1.0 => {
                        self.err(
                            &path,
                            span,
                            format!(
                                "`{path}` = {v} is a relative bound (±{}%) and must be < 1; for an absolute interval write `{name} = [lo, hi]`",
                                v * 100.0
                            ),
                        );
                        ok = false;
                    }
                    Some(v) => bounds[i] = Some(ParamBound::Relative(v)),
                    None => ok = false,
                },
            }
        }
        ok.then_some(Uncertainty {
            bounds,
            given: true,
        })
    }

    /// `[controller] adaptation = [ω_k, ω_b, ω_c]` (rad/s), each > 0, read by `adaptive_barrier`.
    pub(super) fn adaptation(
        &mut self,
        t: &Tbl<'_>,
        law: Option<&str>,
    ) -> Option<Option<[f64; 3]>> {
        let a = self.array::<3>(t, "adaptation", Bound::Positive, None)?;
        if a.is_some() && law.is_some_and(|l| l != "adaptive_barrier") {
            let (k, n) = t.get("adaptation")?;
            let path = t.key_path("adaptation");
            self.err(
                &path,
                node_span(k, n),
                format!(
                    "`{path}` is read only by the `adaptive_barrier` law (this spec's law is `{}`)",
                    law.unwrap_or_default()
                ),
            );
            return None;
        }
        Some(a)
    }
}

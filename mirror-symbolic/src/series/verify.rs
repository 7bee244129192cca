//! The check no branch skips: the series against an accurate evaluation of the closed form
//! at points spread over the part of the interval the branch serves.
//!
//! The reference at a point x is the Taylor arithmetic of the closed form about x itself
//! (the same series machinery, at a regular point): its coefficients are the derivatives
//! divided by k!, each with a running bound on its rounding error, so the comparison tells a
//! series that is wrong apart from a closed form that is ill-conditioned there. Points where
//! the reference's own bound exceeds [`REFERENCE_TOLERANCE`] (too near the removable point,
//! where the closed form cancels) are skipped; at least [`MIN_POINTS`] must remain.

use super::growth::Growth;
use super::{taylor, Series, U};
use crate::graph::{Graph, NodeId, SymbolId};

/// The fewest points a branch is verified at.
pub const MIN_POINTS: usize = 16;

/// A point is used when the reference's rounding bound there is at most this, relative to
/// the magnitude of the branch's terms (the bound is a worst case: the reference is usually
/// far better). The check is |branch − reference| ≤ claim + the reference's bound.
const REFERENCE_TOLERANCE: f64 = 1e-8;

/// What the verification of one branch found.
#[derive(Clone, Debug)]
pub struct Verification {
    /// The claimed error per derivative order (largest over the points), relative to the
    /// magnitude of the terms.
    pub bound: Vec<f64>,
    /// The measured |branch − reference| per derivative order (largest over the points),
    /// same measure.
    pub measured: Vec<f64>,
    /// The reference's own rounding bound per derivative order (largest over the points),
    /// same measure: the measured error is meaningful down to this.
    pub resolution: Vec<f64>,
    /// How many points had a reference accurate enough to verify against.
    pub points: usize,
    /// The worst excess of measured error over the claim: (θ, order, measured, claimed).
    pub violation: Option<(f64, usize, f64, f64)>,
}

impl Verification {
    /// Nothing verified yet, for derivatives up to `orders − 1`.
    fn empty(orders: usize) -> Self {
        Verification {
            bound: vec![0.0; orders],
            measured: vec![0.0; orders],
            resolution: vec![0.0; orders],
            points: 0,
            violation: None,
        }
    }

    /// Whether the branch holds its claim at enough points.
    pub fn holds(&self) -> bool {
        self.violation.is_none() && self.points >= MIN_POINTS
    }
}

/// The branch `coeffs` (the first `terms` coefficients of `full`, about `center`, taken for
/// |x − center| < `radius`) against the closed form `body` on the part of `interval` it
/// serves, for derivatives up to `max_order`; `growth` bounds the truncated tail.
#[allow(clippy::too_many_arguments)]
pub fn verify(
    graph: &Graph,
    body: NodeId,
    var: SymbolId,
    full: &Series,
    growth: &Growth,
    terms: usize,
    (center, radius): (f64, f64),
    (lo, hi): (f64, f64),
    max_order: usize,
) -> Verification {
    let orders = max_order + 1;
    let subject = Subject {
        graph,
        body,
        var,
        full,
        growth,
        terms,
        center,
        scale: (hi - lo).abs().max(1e-300),
        orders,
    };
    let mut out = Verification::empty(orders);
    let sides: Vec<(f64, f64)> = [(1.0, hi - center), (-1.0, center - lo)]
        .into_iter()
        .map(|(s, room)| (s, radius.min(room)))
        .filter(|&(_, ext)| ext > 0.0)
        .collect();
    if sides.is_empty() {
        return out;
    }
    // First 16 points a side over [¼, 1)·extent; more, closer in, when too few are usable.
    for (per_side, from) in [(16usize, 0.25), (48, 0.02)] {
        out = Verification::empty(orders);
        for &(sign, ext) in &sides {
            for i in 0..per_side {
                let f = from + (0.999 - from) * i as f64 / (per_side - 1) as f64;
                let h = sign * ext * f;
                subject.check_point(h, &mut out);
            }
        }
        if out.points >= MIN_POINTS || out.violation.is_some() {
            break;
        }
    }
    out
}

/// One branch under verification: the closed form `body` in `var`, the first `terms`
/// coefficients of `full` about `center`, the tail `growth` bounds, derivatives below
/// `orders`, and the interval's width `scale` (the reference's step scale).
struct Subject<'a> {
    graph: &'a Graph,
    body: NodeId,
    var: SymbolId,
    full: &'a Series,
    growth: &'a Growth,
    terms: usize,
    center: f64,
    scale: f64,
    orders: usize,
}

impl Subject<'_> {
    /// Verifies the branch at `center + h` into `out` (skipped when the reference is not
    /// accurate enough there).
    fn check_point(&self, h: f64, out: &mut Verification) {
        let Subject {
            graph,
            body,
            var,
            full,
            growth,
            terms,
            center,
            scale,
            orders,
        } = *self;
        let x = center + h;
        let reference = taylor(graph, body, var, x, orders, scale)
            .ok()
            .filter(|r| r.valid >= orders);
        let mut rows = Vec::with_capacity(orders);
        let mut usable = reference.is_some();
        for m in 0..orders {
            let fact: f64 = (1..=m).map(|j| j as f64).product();
            let (want, want_err) = reference
                .as_ref()
                .map_or((f64::NAN, f64::NAN), |r| (r.c[m] * fact, r.e[m] * fact));
            // The branch's m-th derivative, its term magnitude and its coefficients' rounding.
            let (mut val, mut mag, mut cerr) = (0.0, 0.0, 0.0);
            for k in (m..terms).rev() {
                let w: f64 = (0..m).map(|j| (k - j) as f64).product();
                val = val * h + full.c[k] * w;
                mag = mag * h.abs() + (full.c[k] * w).abs();
                cerr = cerr * h.abs() + full.e[k] * w;
            }
            let mag = mag.max(f64::MIN_POSITIVE);
            let claim = (growth.tail(full, terms, m, h) + cerr) / mag + 2.0 * terms as f64 * U;
            out.bound[m] = out.bound[m].max(claim);
            usable &= want.is_finite() && want_err <= REFERENCE_TOLERANCE * mag;
            rows.push((val, want, want_err, mag, claim));
        }
        if !usable {
            return;
        }
        out.points += 1;
        for (m, (val, want, want_err, mag, claim)) in rows.into_iter().enumerate() {
            let diff = (val - want).abs();
            let measured = diff / mag;
            out.measured[m] = out.measured[m].max(measured);
            out.resolution[m] = out.resolution[m].max(want_err / mag);
            let excess = (diff - want_err) / mag;
            // NaN (an excess that is not a number) is a violation too.
            let within = excess <= claim;
            if !within && out.violation.is_none_or(|v| measured / claim > v.2 / v.3) {
                out.violation = Some((x, m, measured, claim));
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::parse::{parse_str, Scope};

    /// A 40-term series of (1 − √(1 − θ/0.05))/θ used to 0.042 (84 % of its radius): with a
    /// growth that hides the tail the claim is broken and the verification says where; with
    /// the fitted growth the claim is honest (large) and holds.
    #[test]
    fn a_branch_past_its_claim_is_caught() {
        let mut g = Graph::new();
        let th = g.var("theta");
        let scope = Scope::from([("theta".to_string(), th)]);
        let body = parse_str(&mut g, "(1 - sqrt(1 - theta / 0.05)) / theta", &scope).unwrap();
        let var = g.find_symbol("theta").unwrap();
        let full = taylor(&g, body, var, 0.0, 64, 0.05).unwrap();
        let hidden = Growth {
            a: f64::NEG_INFINITY,
            b: f64::NEG_INFINITY,
            g: 0.0,
            known: 40,
            points: 0,
        };
        let v = verify(
            &g,
            body,
            var,
            &full,
            &hidden,
            40,
            (0.0, 0.042),
            (-0.01, 0.045),
            3,
        );
        assert!(v.points >= MIN_POINTS, "{v:?}");
        let (x, _, measured, claim) = v.violation.expect("caught");
        assert!(x > 0.03 && measured > 1e3 * claim, "{v:?}");
        let fitted = Growth::fit(&full, f64::INFINITY);
        let v = verify(
            &g,
            body,
            var,
            &full,
            &fitted,
            40,
            (0.0, 0.042),
            (-0.01, 0.045),
            3,
        );
        assert!(v.holds(), "{v:?}");
        assert!(
            v.bound[3] > 1e-4,
            "an honest claim at 84 % of the radius: {:?}",
            v.bound
        );
    }
}

//! Where an expression stops being analytic near a point: the singular points that bound the
//! radius of convergence of its Taylor series there.
//!
//! A series about a removable point converges up to the nearest singular point in the
//! complex plane. The graph locates the ones it can see: real zeros of denominators (that do
//! not cancel), of logarithm and square-root arguments, of non-integer power bases, the
//! edges ±1 of asin and acos arguments, and the poles of tan, over a reach on either side of
//! the centre (outside the operating range too: a touch angle just past it is the typical
//! case). A local minimum of such an argument's magnitude that does not reach zero marks a
//! complex-conjugate pair of zeros; a quadratic model of the argument there estimates their
//! distance.

use super::branch::{bisect, PointEval};
use super::taylor;
use crate::graph::{Graph, Node, NodeId, SymbolId};
use crate::program::Func;

/// Grid points per side of the scan.
const GRID: usize = 2048;

/// The distance from `center` to the nearest singular point of `body` (kernels expanded)
/// within `reach` on either side, real or an estimated complex pair; infinite when none.
/// `center` itself and removable zeros of denominators are not singular points.
pub fn nearest_singular_distance(
    graph: &mut Graph,
    body: NodeId,
    var: SymbolId,
    center: f64,
    reach: f64,
) -> f64 {
    let mut cands: Vec<(NodeId, bool)> = Vec::new(); // (argument, a denominator: may cancel)
    for id in graph.topo_order(&[body]) {
        match graph.node(id).clone() {
            Node::Pow(b, n) if n < 0 => cands.push((b, true)),
            Node::Powf(b, e) if graph.as_const(e).is_none_or(|x| x.fract() != 0.0) => {
                cands.push((b, false));
            }
            Node::Call(Func::Ln | Func::Log10 | Func::Sqrt, a) => cands.push((a, false)),
            Node::Call(Func::Ln1p, a) => {
                let one = graph.constant(1.0);
                cands.push((graph.add(one, a), false));
            }
            Node::Call(Func::Asin | Func::Acos, a) => {
                let one = graph.constant(1.0);
                cands.push((graph.sub(one, a), false));
                cands.push((graph.add(one, a), false));
            }
            Node::Call(Func::Tan, a) => cands.push((graph.call(Func::Cos, a), true)),
            Node::Call(Func::Atan, a) => {
                // atan has branch points at ±i: where 1 + a² = 0.
                let one = graph.constant(1.0);
                let a2 = graph.mul(a, a);
                cands.push((graph.add(one, a2), false));
            }
            _ => {}
        }
    }
    cands.retain(|(c, _)| graph.depends_on(*c, var));
    cands.sort();
    cands.dedup();
    if cands.is_empty() || !(reach > 0.0 && reach.is_finite()) {
        return f64::INFINITY;
    }
    let nodes: Vec<NodeId> = cands.iter().map(|c| c.0).collect();
    let mut pe = PointEval::new(graph, &nodes, var);
    let xs: Vec<f64> = (0..=2 * GRID)
        .map(|i| center - reach + reach * i as f64 / GRID as f64)
        .collect();
    let vals: Vec<Vec<f64>> = xs.iter().map(|&x| pe.eval(x)).collect();
    let tiny = reach * 1e-9;
    let mut nearest = f64::INFINITY;
    for (ci, &(_, denominator)) in cands.iter().enumerate() {
        for i in 0..xs.len() {
            let v = vals[i][ci];
            let real = if v == 0.0 {
                Some(xs[i])
            } else if i + 1 < xs.len() {
                let w = vals[i + 1][ci];
                (v.is_finite() && w.is_finite() && w != 0.0 && (v < 0.0) != (w < 0.0))
                    .then(|| bisect(&mut pe, ci, xs[i], xs[i + 1], v))
            } else {
                None
            };
            if let Some(x) = real {
                let d = (x - center).abs();
                if d <= tiny || d >= nearest {
                    continue;
                }
                // A denominator's zero may cancel (a removable point of another kind).
                if denominator
                    && taylor(graph, body, var, x, 24, reach * 0.01).is_ok_and(|s| s.valid > 4)
                {
                    continue;
                }
                nearest = d;
                continue;
            }
            // A local minimum of |v| that stays away from zero: complex zeros x0 ± i·y.
            if i == 0 || i + 1 >= xs.len() || denominator {
                continue;
            }
            let (u, w) = (vals[i - 1][ci], vals[i + 1][ci]);
            if !(u.is_finite() && w.is_finite() && v.is_finite()) {
                continue;
            }
            if (u < 0.0) != (v < 0.0) || (w < 0.0) != (v < 0.0) {
                continue;
            }
            if !(v.abs() < u.abs() && v.abs() <= w.abs()) {
                continue;
            }
            let step = xs[i + 1] - xs[i];
            let curv = (u + w - 2.0 * v) / (step * step); // f″
            let slope = (w - u) / (2.0 * step);
            if curv == 0.0 || (curv > 0.0) != (v > 0.0) {
                continue;
            }
            // f(x) ≈ v + slope·t + ½f″t²: zeros at t = (−slope ± √(slope² − 2f″v))/f″.
            let disc = 2.0 * curv * v - slope * slope;
            if disc <= 0.0 {
                continue;
            }
            let (re, im) = (xs[i] - slope / curv - center, disc.sqrt() / curv.abs());
            nearest = nearest.min(re.hypot(im));
        }
    }
    nearest
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::parse::{parse_str, Scope};

    fn distance(src: &str, reach: f64) -> f64 {
        let mut g = Graph::new();
        let th = g.var("theta");
        let scope = Scope::from([("theta".to_string(), th)]);
        let body = parse_str(&mut g, src, &scope).expect("parses");
        let var = g.find_symbol("theta").expect("theta");
        nearest_singular_distance(&mut g, body, var, 0.0, reach)
    }

    #[test]
    fn locates_each_kind() {
        let near = |a: f64, b: f64| (a - b).abs() <= 1e-12 * b.abs();
        assert!(near(distance("ln(1 - theta / 0.05) / theta", 0.1), 0.05));
        assert!(near(distance("sqrt(1 - theta / 0.05)", 0.1), 0.05));
        assert!(near(distance("asin(theta / 0.05) / theta", 0.1), 0.05));
        assert!(near(
            distance("1 / (theta + 0.03) + sin(theta) / theta", 0.1),
            0.03
        ));
        assert!(near(distance("powf(0.04 - theta, 0.5)", 0.1), 0.04));
        // θ = 0 is removable, the pole at 0.07 is beyond the reach.
        assert!(distance("sin(theta) / theta / (1 - theta / 0.07)", 0.05).is_infinite());
        // A pair of complex branch points 0.01 ± 0.02i: |·| = 0.02236.
        let d = distance("ln((theta - 0.01) * (theta - 0.01) + 0.0004)", 0.1);
        assert!((d / 0.02236 - 1.0).abs() < 1e-3, "{d}");
        // atan(θ/0.02): branch points at ±0.02i.
        let d = distance("atan(theta / 0.02)", 0.1);
        assert!((d / 0.02 - 1.0).abs() < 1e-3, "{d}");
    }
}

//! Reference trajectories `y_d(t)` with derivatives up to `y_d‴`.
//!
//! [`Scan`] is the sine scan (31) of the paper; [`Setpoint`] is a sequence of holds and
//! degree-9 moves (32), allocation-free with a fixed capacity. Any closure
//! `Fn(f64) -> [f64; 4]` is a [`Reference`] too.

use crate::traits::Reference;
use core::f64::consts::PI;

/// Any closure returning `[y_d, ẏ_d, ÿ_d, y_d‴]` is a reference.
impl<F> Reference for F
where
    F: Fn(f64) -> [f64; 4],
{
    fn eval(&self, t: f64) -> [f64; 4] {
        self(t)
    }
}

/// Sine scan (31): `y_d = 0.5·A·(1 + sin(2πt/T − π/2))`, from 0 up to `A` and back each period.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Scan {
    /// Peak-to-peak amplitude A, in rad.
    pub amplitude: f64,
    /// Period T, in s.
    pub period: f64,
}

impl Scan {
    /// A scan of peak-to-peak amplitude `amplitude` (rad) and period `period` (s).
    pub fn new(amplitude: f64, period: f64) -> Self {
        Self { amplitude, period }
    }
}

impl Reference for Scan {
    fn eval(&self, t: f64) -> [f64; 4] {
        let w = 2.0 * PI / self.period;
        let phase = w * t - 0.5 * PI;
        let (s, c) = (libm::sin(phase), libm::cos(phase));
        let h = 0.5 * self.amplitude;
        [h * (1.0 + s), h * w * c, -h * w * w * s, -h * w * w * w * c]
    }
}

/// The degree-9 blend (32) from `y_i` at `t_i` to `y_f` at `t_f`, with exact derivatives: its
/// velocity, acceleration, jerk and snap vanish at both ends (the paper's τ⁵·Σ a_i τ^i, often
/// miscalled a quintic; its peak velocity is 315/128·Δy/Δt, not a quintic's 15/8·Δy/Δt).
///
/// `y = y_i + (y_f − y_i)·τ⁵·(126 − 420τ + 540τ² − 315τ³ + 70τ⁴)`, `τ = (t − t_i)/(t_f − t_i)`;
/// τ is clamped to [0, 1], so outside the move the value holds and the derivatives are zero.
/// Requires `t_f > t_i`.
pub fn blend9(y_i: f64, y_f: f64, t_i: f64, t_f: f64, t: f64) -> [f64; 4] {
    let dt = t_f - t_i;
    let tau = ((t - t_i) / dt).clamp(0.0, 1.0);
    let dy = y_f - y_i;
    // p(τ) = 126τ⁵ − 420τ⁶ + 540τ⁷ − 315τ⁸ + 70τ⁹ and its first three derivatives.
    let t2 = tau * tau;
    let t3 = t2 * tau;
    let t4 = t3 * tau;
    let p = t4 * tau * (126.0 + tau * (-420.0 + tau * (540.0 + tau * (-315.0 + tau * 70.0))));
    let p1 = t4 * (630.0 + tau * (-2520.0 + tau * (3780.0 + tau * (-2520.0 + tau * 630.0))));
    let p2 = t3 * (2520.0 + tau * (-12600.0 + tau * (22680.0 + tau * (-17640.0 + tau * 5040.0))));
    let p3 =
        t2 * (7560.0 + tau * (-50400.0 + tau * (113400.0 + tau * (-105840.0 + tau * 35280.0))));
    let r = 1.0 / dt;
    [
        y_i + dy * p,
        dy * p1 * r,
        dy * p2 * r * r,
        dy * p3 * r * r * r,
    ]
}

/// One piece of a [`Setpoint`] reference: a hold (`y_start == y_end`) or a degree-9 move.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Segment {
    /// Start time, in s.
    pub t_start: f64,
    /// End time, in s.
    pub t_end: f64,
    /// Value at the start, in rad.
    pub y_start: f64,
    /// Value at the end, in rad.
    pub y_end: f64,
}

/// Why a [`Setpoint`] could not be built.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SetpointError {
    /// More segments than the fixed capacity `N`.
    Overflow,
    /// A duration was not finite or negative (moves must be strictly positive).
    BadDuration,
    /// `targets`, `move_times` and `hold_times` have inconsistent lengths.
    LengthMismatch,
}

impl core::fmt::Display for SetpointError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(match self {
            SetpointError::Overflow => "too many set-point segments for the fixed capacity",
            SetpointError::BadDuration => {
                "set-point durations must be finite, moves > 0, holds ≥ 0"
            }
            SetpointError::LengthMismatch => {
                "need hold_times.len() == targets.len() + 1 and move_times.len() == targets.len()"
            }
        })
    }
}

/// Default hold time of the Fig. 7 time line (paper-corrections §14), in s.
pub const DEFAULT_HOLD: f64 = 2e-3;
/// Default move time of the Fig. 7 time line (paper-corrections §14), in s.
pub const DEFAULT_MOVE: f64 = 5e-3;

/// Set-point reference: holds and degree-9 moves, starting at t = 0, with at most `N` segments.
///
/// Before t = 0 it holds the start value; after the last segment it holds the last value.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Setpoint<const N: usize = 16> {
    segments: [Segment; N],
    len: usize,
    start: f64,
}

impl<const N: usize> Setpoint<N> {
    /// An empty reference that holds `start` (rad) forever; extend it with [`Self::hold`] and
    /// [`Self::move_to`].
    pub fn new(start: f64) -> Self {
        let empty = Segment {
            t_start: 0.0,
            t_end: 0.0,
            y_start: start,
            y_end: start,
        };
        Self {
            segments: [empty; N],
            len: 0,
            start,
        }
    }

    /// The segments built so far.
    pub fn segments(&self) -> &[Segment] {
        &self.segments[..self.len]
    }

    /// End time of the last segment (0 for an empty reference), in s.
    pub fn duration(&self) -> f64 {
        self.segments().last().map_or(0.0, |s| s.t_end)
    }

    /// Value at the end of the last segment, in rad.
    pub fn final_value(&self) -> f64 {
        self.segments().last().map_or(self.start, |s| s.y_end)
    }

    fn push(&mut self, duration: f64, y_end: f64) -> Result<&mut Self, SetpointError> {
        if self.len >= N {
            return Err(SetpointError::Overflow);
        }
        let t_start = self.duration();
        let y_start = self.final_value();
        self.segments[self.len] = Segment {
            t_start,
            t_end: t_start + duration,
            y_start,
            y_end,
        };
        self.len += 1;
        Ok(self)
    }

    /// Appends a hold of `duration` s at the current value (a zero duration adds nothing).
    pub fn hold(&mut self, duration: f64) -> Result<&mut Self, SetpointError> {
        if !(duration.is_finite() && duration >= 0.0) {
            return Err(SetpointError::BadDuration);
        }
        if duration == 0.0 {
            return Ok(self);
        }
        let y = self.final_value();
        self.push(duration, y)
    }

    /// Appends a degree-9 move (32) to `target` (rad) taking `duration` s (> 0).
    pub fn move_to(&mut self, target: f64, duration: f64) -> Result<&mut Self, SetpointError> {
        if !(duration.is_finite() && duration > 0.0) {
            return Err(SetpointError::BadDuration);
        }
        self.push(duration, target)
    }

    /// General builder: `hold_times[0]`, then for each target a move of `move_times[i]` and a
    /// hold of `hold_times[i + 1]`.
    pub fn from_parts(
        start: f64,
        targets: &[f64],
        move_times: &[f64],
        hold_times: &[f64],
    ) -> Result<Self, SetpointError> {
        if move_times.len() != targets.len() || hold_times.len() != targets.len() + 1 {
            return Err(SetpointError::LengthMismatch);
        }
        let mut sp = Self::new(start);
        sp.hold(hold_times[0])?;
        for ((&y, &tm), &th) in targets.iter().zip(move_times).zip(&hold_times[1..]) {
            sp.move_to(y, tm)?;
            sp.hold(th)?;
        }
        Ok(sp)
    }

    /// The Fig. 7 time line (paper-corrections §14): hold, move to `target`, hold, move back to `start`,
    /// hold; every hold lasts `hold_time` and every move `move_time`.
    pub fn there_and_back(
        start: f64,
        target: f64,
        move_time: f64,
        hold_time: f64,
    ) -> Result<Self, SetpointError> {
        Self::from_parts(
            start,
            &[target, start],
            &[move_time, move_time],
            &[hold_time, hold_time, hold_time],
        )
    }

    /// [`Self::there_and_back`] with the default 5 ms moves and 2 ms holds.
    pub fn paper(start: f64, target: f64) -> Result<Self, SetpointError> {
        Self::there_and_back(start, target, DEFAULT_MOVE, DEFAULT_HOLD)
    }
}

impl<const N: usize> Reference for Setpoint<N> {
    fn eval(&self, t: f64) -> [f64; 4] {
        let segs = self.segments();
        if segs.is_empty() || t <= 0.0 {
            return [self.start, 0.0, 0.0, 0.0];
        }
        // Segments are contiguous and sorted: find the first one that ends at or after t.
        for s in segs {
            if t <= s.t_end {
                if s.y_start == s.y_end || s.t_end <= s.t_start {
                    return [s.y_end, 0.0, 0.0, 0.0];
                }
                return blend9(s.y_start, s.y_end, s.t_start, s.t_end, t);
            }
        }
        [self.final_value(), 0.0, 0.0, 0.0]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn blend9_peak_velocity_is_315_over_128() {
        // The degree-9 blend's peak ω is at τ = ½: 630·τ⁴(1 − τ)⁴ = 315/128, not 15/8.
        let [_, v, a, _] = blend9(0.0, 1.0, 0.0, 1.0, 0.5);
        assert!((v - 315.0 / 128.0).abs() < 1e-15, "{v}");
        assert!(a.abs() < 1e-12, "{a}");
        let [_, v1, a1, j1] = blend9(0.0, 1.0, 0.0, 1.0, 1e-3);
        assert!(
            v1.abs() < 1e-9 && a1.abs() < 1e-5 && j1.abs() < 1e-2,
            "{v1} {a1} {j1}"
        );
    }

    #[test]
    fn blend9_boundaries() {
        let a = blend9(1.0, 3.0, 0.5, 1.5, 0.5);
        let b = blend9(1.0, 3.0, 0.5, 1.5, 1.5);
        assert_eq!(a, [1.0, 0.0, 0.0, 0.0]);
        assert!((b[0] - 3.0).abs() < 1e-14);
        for v in &b[1..] {
            assert!(v.abs() < 1e-9, "{b:?}");
        }
        let m = blend9(1.0, 3.0, 0.5, 1.5, 1.0);
        assert!((m[0] - 2.0).abs() < 1e-14);
    }

    #[test]
    fn blend9_derivatives_match_differences() {
        let (ti, tf) = (0.002, 0.007);
        for k in 1..10 {
            let t = ti + (tf - ti) * k as f64 / 10.0;
            let h = 1e-7;
            let p = blend9(0.0, 0.04, ti, tf, t + h);
            let m = blend9(0.0, 0.04, ti, tf, t - h);
            let c = blend9(0.0, 0.04, ti, tf, t);
            for i in 0..3 {
                let fd = (p[i] - m[i]) / (2.0 * h);
                let scale = c[i + 1]
                    .abs()
                    .max(1e-3 * 0.04 / (tf - ti).powi(i as i32 + 1));
                assert!((fd - c[i + 1]).abs() < 1e-5 * scale, "i={i} t={t}");
            }
        }
    }

    #[test]
    fn setpoint_timeline_and_overflow() {
        let sp: Setpoint = Setpoint::paper(0.0, 0.04).unwrap();
        assert_eq!(sp.segments().len(), 5);
        assert!((sp.duration() - 0.016).abs() < 1e-15);
        assert_eq!(sp.eval(0.001), [0.0, 0.0, 0.0, 0.0]);
        assert!((sp.eval(0.008)[0] - 0.04).abs() < 1e-15);
        assert!((sp.eval(0.0045)[0] - 0.02).abs() < 1e-12);
        assert_eq!(sp.eval(1.0)[0], 0.0);
        let mut small = Setpoint::<2>::new(0.0);
        small.hold(1.0).unwrap();
        small.move_to(1.0, 1.0).unwrap();
        assert_eq!(small.hold(1.0).unwrap_err(), SetpointError::Overflow);
        // Continuity of all derivatives at segment joints.
        for s in sp.segments() {
            let a = sp.eval(s.t_end - 1e-12);
            let b = sp.eval(s.t_end + 1e-12);
            assert!((a[0] - b[0]).abs() < 1e-12);
            assert!((a[1] - b[1]).abs() < 1e-6);
        }
    }

    #[test]
    fn scan_derivatives_match_differences() {
        let s = Scan::new(0.0436, 0.02);
        assert!(s.eval(0.0)[0].abs() < 1e-18);
        assert!((s.eval(0.01)[0] - 0.0436).abs() < 1e-15);
        for k in 0..20 {
            let t = 0.001 * k as f64;
            let h = 1e-7;
            let (p, m, c) = (s.eval(t + h), s.eval(t - h), s.eval(t));
            for i in 0..3 {
                let fd = (p[i] - m[i]) / (2.0 * h);
                let scale = 0.0436 * (2.0 * PI / 0.02f64).powi(i as i32 + 1);
                assert!((fd - c[i + 1]).abs() < 1e-6 * scale, "i={i} t={t}");
            }
        }
    }

    #[test]
    fn closures_are_references() {
        let r = |t: f64| [t, 1.0, 0.0, 0.0];
        assert_eq!(r.eval(2.0), [2.0, 1.0, 0.0, 0.0]);
    }
}

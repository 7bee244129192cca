//! Timing primitives: the seeded state table, medians, per-call and wall-time measurement.

use std::hint::black_box;
use std::time::Instant;

use crate::builtin::rectangular;

/// A pseudo-random number generator (xorshift64*), deterministic across runs.
struct Rng(u64);

impl Rng {
    fn next_f64(&mut self) -> f64 {
        let mut x = self.0;
        x ^= x >> 12;
        x ^= x << 25;
        x ^= x >> 27;
        self.0 = x;
        (x.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 11) as f64 / (1u64 << 53) as f64
    }

    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.next_f64()
    }
}

/// Which part of the operating range the table's θ come from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ThetaRegion {
    /// Uniform over [THETA_MIN, THETA_MAX].
    Mixed,
    /// |θ| ≥ the series radius (closed-form block).
    ClosedForm,
    /// |θ| < the series radius (series block).
    Series,
}

/// `n` controller inputs `[θ, ω, V_ap, y_d, ẏ_d, ÿ_d, y_d⃛]`: θ in the operating range,
/// ω in ±20 rad/s, V_ap in 110…340 V, y_d within ±κ1/2 of θ, ẏ_d within ±κ2/2 of ω and
/// scan-like higher derivatives.
pub fn state_table(n: usize, region: ThetaRegion, seed: u64) -> Vec<[f64; 7]> {
    let mut r = Rng(seed | 1);
    let (lo, hi) = (rectangular::THETA_MIN, rectangular::THETA_MAX);
    let rad = rectangular::SERIES_RADIUS;
    let kappa = rectangular::KAPPA;
    let mut v = Vec::with_capacity(n);
    while v.len() < n {
        let theta = match region {
            ThetaRegion::Mixed => r.uniform(lo, hi),
            ThetaRegion::ClosedForm => r.uniform(rad.max(lo), hi),
            ThetaRegion::Series => r.uniform(lo.max(-rad), hi.min(rad)),
        };
        let omega = r.uniform(-20.0, 20.0);
        let vap = r.uniform(110.0, 340.0);
        let yd = theta + r.uniform(-0.5, 0.5) * kappa[0];
        let yd1 = omega + r.uniform(-0.5, 0.5) * kappa[1];
        let yd2 = r.uniform(-3e4, 3e4);
        let yd3 = r.uniform(-4e7, 4e7);
        v.push([theta, omega, vap, yd, yd1, yd2, yd3]);
    }
    v
}

pub(super) fn median(mut v: Vec<f64>) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// Median over `repeats` passes of ns per item; `f` evaluates one item and returns a value
/// that is accumulated into a sink. Slow passes reduce the repetition count to keep the
/// measurement near half a second (at least 5 passes, or `repeats` if smaller).
pub(super) fn per_call_ns<T, F: FnMut(&T) -> f64>(items: &[T], repeats: usize, mut f: F) -> f64 {
    if items.is_empty() {
        return f64::NAN;
    }
    let pass = |f: &mut F| {
        let t0 = Instant::now();
        let mut sink = 0.0;
        for it in black_box(items) {
            sink += f(black_box(it));
        }
        black_box(sink);
        t0.elapsed().as_secs_f64() * 1e9 / items.len() as f64
    };
    let first = pass(&mut f); // warm-up
    let budget = 0.5e9 / (first * items.len() as f64).max(1.0);
    let reps = repeats
        .max(1)
        .min((budget as usize).max(5.min(repeats.max(1))));
    median((0..reps).map(|_| pass(&mut f)).collect())
}

/// Median wall time (ms) of `reps` runs of `f`.
pub(super) fn time_ms<R>(reps: usize, mut f: impl FnMut() -> R) -> (f64, R) {
    let mut times = Vec::new();
    let mut last = None;
    for _ in 0..reps.max(1) {
        let t0 = Instant::now();
        let r = black_box(f());
        times.push(t0.elapsed().as_secs_f64() * 1e3);
        last = Some(r);
    }
    let r = last.expect("at least one run");
    (median(times), r)
}

pub(super) fn sum5(o: [f64; 5]) -> f64 {
    o[0] + o[1] + o[2] + o[3] + o[4]
}

pub(super) fn sum4(o: [f64; 4]) -> f64 {
    o[0] + o[1] + o[2] + o[3]
}

/// The CPU model and logical CPU count.
pub fn machine() -> String {
    let model = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split(':').nth(1))
                .map(|m| m.trim().to_string())
        })
        .unwrap_or_else(|| "unknown CPU".into());
    let n = std::thread::available_parallelism().map_or(0, |n| n.get());
    format!("{model}, {n} logical CPUs")
}

/// The current time in UTC as `YYYY-MM-DD HH:MM` (from the system clock).
pub fn date_utc() -> String {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    utc_from_unix(secs)
}

/// `YYYY-MM-DD HH:MM` of `secs` seconds after 1970-01-01 00:00 UTC (proleptic Gregorian).
pub fn utc_from_unix(secs: u64) -> String {
    let days = (secs / 86_400) as i64;
    let rem = secs % 86_400;
    // Howard Hinnant's civil_from_days.
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!(
        "{y:04}-{m:02}-{d:02} {:02}:{:02}",
        rem / 3600,
        (rem % 3600) / 60
    )
}

/// The 1-minute load average (`/proc/loadavg`), where the system has one.
pub fn load_average() -> Option<f64> {
    std::fs::read_to_string("/proc/loadavg")
        .ok()?
        .split_whitespace()
        .next()?
        .parse()
        .ok()
}

//! `std` only: a `Vec`-backed trace recorder, a CSV writer and the JSON run summary.

use crate::sim::{Observer, Sample, SimResult};
use std::io::{self, Write};

/// CSV header of [`Trace::write_csv`]: each column's name ends in its SI unit (z3 is in V²).
pub const CSV_HEADER: &str = "t_s,theta_rad,omega_rad_s,vap_v,yd_rad,u_v,z1_rad,z2_rad_s,z3_v2";

/// Records every sample it observes.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Trace {
    /// The samples, in time order.
    pub samples: Vec<Sample>,
    /// The controller's internal state x_c at each sample (empty for a static law).
    pub controller_states: Vec<Vec<f64>>,
    /// The names of x_c's components, as CSV columns (set by the caller that knows them).
    pub state_names: Vec<String>,
}

impl Observer for Trace {
    fn on_sample(&mut self, sample: &Sample) {
        self.samples.push(*sample);
    }

    fn on_controller_state(&mut self, _t: f64, xc: &[f64]) {
        self.controller_states.push(xc.to_vec());
    }
}

impl Trace {
    /// An empty trace.
    pub fn new() -> Self {
        Self::default()
    }

    /// Number of samples.
    pub fn len(&self) -> usize {
        self.samples.len()
    }

    /// Whether no sample was recorded.
    pub fn is_empty(&self) -> bool {
        self.samples.is_empty()
    }

    /// `(x(s), y(s))` for every sample, e.g. `trace.series(|s| s.t * 1e3, |s| s.theta)`.
    pub fn series(
        &self,
        x: impl Fn(&Sample) -> f64,
        y: impl Fn(&Sample) -> f64,
    ) -> Vec<(f64, f64)> {
        self.samples.iter().map(|s| (x(s), y(s))).collect()
    }

    /// Writes the trace as CSV in SI units with header [`CSV_HEADER`], then one column per
    /// internal state of the controller (named by [`Trace::state_names`], `xc{i}` where
    /// unnamed).
    pub fn write_csv<W: Write>(&self, mut w: W) -> io::Result<()> {
        let nc = self.controller_states.first().map_or(0, Vec::len);
        write!(w, "{CSV_HEADER}")?;
        for i in 0..nc {
            match self.state_names.get(i) {
                Some(n) => write!(w, ",{n}")?,
                None => write!(w, ",xc{i}")?,
            }
        }
        writeln!(w)?;
        for (k, s) in self.samples.iter().enumerate() {
            write!(
                w,
                "{:e},{:e},{:e},{:e},{:e},{:e},{:e},{:e},{:e}",
                s.t, s.theta, s.omega, s.vap, s.yd, s.u, s.z1, s.z2, s.z3
            )?;
            if let Some(xc) = self.controller_states.get(k) {
                for v in xc {
                    write!(w, ",{v:e}")?;
                }
            }
            writeln!(w)?;
        }
        Ok(())
    }

    /// x_c,i over the samples, `(x(s), xc_i)` (empty when the controller has no state i).
    pub fn state_series(&self, x: impl Fn(&Sample) -> f64, i: usize) -> Vec<(f64, f64)> {
        self.samples
            .iter()
            .zip(&self.controller_states)
            .filter_map(|(s, xc)| xc.get(i).map(|v| (x(s), *v)))
            .collect()
    }

    /// The CSV text of [`Trace::write_csv`].
    pub fn to_csv_string(&self) -> String {
        let mut buf = Vec::new();
        self.write_csv(&mut buf)
            .expect("writing to a Vec cannot fail");
        String::from_utf8(buf).expect("CSV is UTF-8")
    }
}

/// The run summary as a JSON value: `stop_reason`, `t_final`, `x0`, `x_final`, `z0`,
/// `z0_inside`, `alpha2_0`, `kappa` and `metrics` (non-finite numbers become `null`).
pub fn summary_value(result: &SimResult) -> serde_json::Value {
    serde_json::to_value(result).expect("SimResult serialises")
}

/// The run summary as pretty-printed JSON text (see [`summary_value`]).
pub fn summary_json(result: &SimResult) -> String {
    serde_json::to_string_pretty(&summary_value(result)).expect("JSON value prints")
}

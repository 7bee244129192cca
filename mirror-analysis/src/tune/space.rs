//! The search space: each law's knobs on a grid, and the observer bandwidths.

use mirror_codegen::spec::ObserverKind;

/// Names of the laws whose knobs `tune` knows.
pub const TUNABLE_LAWS: [&str; 2] = ["barrier_backstepping", "flatness_feedback"];

/// A law's knobs: what `tune` varies (κ1, the tracking bound, and k are the spec's).
#[derive(Clone, Debug, PartialEq)]
pub enum Knobs {
    /// `barrier_backstepping`: κ2, κ3 and σ_z1, σ_z2; the gains are the smallest that satisfy
    /// (18), (19), (25) and (26) for them (the law's own synthesis).
    Barrier {
        /// κ2 (rad/s) and κ3 (V²).
        kappa23: [f64; 2],
        /// σ_z1, σ_z2.
        sigma: [f64; 2],
    },
    /// `flatness_feedback`: its bandwidth.
    Flatness {
        /// `bandwidth_hz`.
        bandwidth_hz: f64,
    },
}

impl Knobs {
    /// The law's name (`[controller] law`).
    pub fn law(&self) -> &'static str {
        match self {
            Knobs::Barrier { .. } => TUNABLE_LAWS[0],
            Knobs::Flatness { .. } => TUNABLE_LAWS[1],
        }
    }

    /// The knobs in words, e.g. `κ2 0.1, κ3 0.25, σ 0.5/0.5` or `bandwidth 2000 Hz`.
    pub fn describe(&self) -> String {
        match self {
            Knobs::Barrier { kappa23, sigma } => format!(
                "κ2 {:.3e}, κ3 {:.3e}, σ {}/{}",
                kappa23[0], kappa23[1], sigma[0], sigma[1]
            ),
            Knobs::Flatness { bandwidth_hz } => format!("bandwidth {bandwidth_hz} Hz"),
        }
    }
}

/// The output feedback of a candidate: none (θ, ω, V_ap measured) or an observer whose
/// bandwidth is a multiple of the law's fastest rate.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Feedback {
    /// Full state: ω is measured.
    FullState,
    /// θ and V_ap measured, ω from an observer with ω_o = `multiple` × the law's fastest rate.
    Observer {
        /// Its kind.
        kind: ObserverKind,
        /// ω_o over the law's fastest rate.
        multiple: f64,
    },
}

impl Feedback {
    /// `none` or the observer's kind name.
    pub fn kind_name(&self) -> &'static str {
        match self {
            Feedback::FullState => "none",
            Feedback::Observer { kind, .. } => kind.as_str(),
        }
    }
}

/// The grids `tune` searches.
#[derive(Clone, Debug, PartialEq)]
pub struct Space {
    /// The laws to search (names from [`TUNABLE_LAWS`]).
    pub laws: Vec<&'static str>,
    /// Factors on the spec's κ2.
    pub kappa2_factors: Vec<f64>,
    /// Factors on the spec's κ3.
    pub kappa3_factors: Vec<f64>,
    /// Values of σ_z1 and of σ_z2 (every pair is tried), each in (0, 1).
    pub sigmas: Vec<f64>,
    /// `flatness_feedback` bandwidths, Hz.
    pub bandwidths_hz: Vec<f64>,
    /// Observer kinds (`None`: full state, ω measured).
    pub observers: Vec<Option<ObserverKind>>,
    /// Observer bandwidths as multiples of the law's fastest rate (`check` asks for ≥ 3).
    pub observer_multiples: Vec<f64>,
}

impl Default for Space {
    /// Both laws; κ2 × 1…0.01, κ3 × 1…1e-4, σ ∈ {0.5, 0.7}; bandwidths 5 kHz…200 Hz; the
    /// extended-state observer at 3, 5 and 8 × the law's rate.
    fn default() -> Self {
        Space {
            laws: TUNABLE_LAWS.to_vec(),
            kappa2_factors: vec![1.0, 0.3, 0.1, 0.03, 0.01],
            kappa3_factors: vec![1.0, 0.1, 0.01, 1e-3, 1e-4],
            sigmas: vec![0.5, 0.7],
            bandwidths_hz: vec![5000.0, 3000.0, 2000.0, 1000.0, 500.0, 200.0],
            observers: vec![Some(ObserverKind::ExtendedState)],
            observer_multiples: vec![3.0, 5.0, 8.0],
        }
    }
}

impl Space {
    /// Every law's knob sets, κ2 and κ3 scaled from the spec's `kappa`.
    pub fn knobs(&self, kappa: [f64; 3]) -> Vec<Knobs> {
        let mut v = Vec::new();
        for law in &self.laws {
            if *law == TUNABLE_LAWS[0] {
                for f2 in &self.kappa2_factors {
                    for f3 in &self.kappa3_factors {
                        for s1 in &self.sigmas {
                            for s2 in &self.sigmas {
                                v.push(Knobs::Barrier {
                                    kappa23: [kappa[1] * f2, kappa[2] * f3],
                                    sigma: [*s1, *s2],
                                });
                            }
                        }
                    }
                }
            } else {
                for bw in &self.bandwidths_hz {
                    v.push(Knobs::Flatness { bandwidth_hz: *bw });
                }
            }
        }
        v
    }

    /// The output-feedback variants of every candidate.
    pub fn feedbacks(&self) -> Vec<Feedback> {
        let mut v = Vec::new();
        for o in &self.observers {
            match o {
                None => v.push(Feedback::FullState),
                Some(kind) => {
                    for m in &self.observer_multiples {
                        v.push(Feedback::Observer {
                            kind: *kind,
                            multiple: *m,
                        });
                    }
                }
            }
        }
        v
    }

    /// Checks the grids; the message names the option.
    pub fn validate(&self) -> Result<(), String> {
        let positive = |flag: &str, v: &[f64], max: f64| -> Result<(), String> {
            if v.is_empty() {
                return Err(format!("{flag} needs at least one value"));
            }
            if v.len() > MAX_GRID {
                return Err(format!(
                    "{flag}: {} values, more than the limit of {MAX_GRID}",
                    v.len()
                ));
            }
            match v
                .iter()
                .find(|x| !(x.is_finite() && **x > 0.0 && **x < max))
            {
                Some(x) if max.is_finite() => {
                    Err(format!("{flag} values must be in (0, {max}), got {x}"))
                }
                Some(x) => Err(format!("{flag} values must be finite and > 0, got {x}")),
                None => Ok(()),
            }
        };
        if self.laws.is_empty() {
            return Err("--law needs at least one law".into());
        }
        if self.laws.contains(&TUNABLE_LAWS[0]) {
            positive("--kappa2-factors", &self.kappa2_factors, f64::INFINITY)?;
            positive("--kappa3-factors", &self.kappa3_factors, f64::INFINITY)?;
            positive("--sigmas", &self.sigmas, 1.0)?;
        }
        if self.laws.contains(&TUNABLE_LAWS[1]) {
            positive("--bandwidths-hz", &self.bandwidths_hz, f64::INFINITY)?;
        }
        if self.observers.is_empty() {
            return Err("--observer needs at least one kind".into());
        }
        if self.observers.iter().any(Option::is_some) {
            positive(
                "--observer-multiples",
                &self.observer_multiples,
                f64::INFINITY,
            )?;
        }
        // Before any candidate is derived: the grids' product bounds the candidates (knob
        // sets with equal gains merge later, so the count can only shrink).
        let n = self.grid_size();
        if n > super::MAX_CANDIDATES {
            return Err(format!(
                "the grids give up to {n} candidates ({}), more than the limit of {}; use fewer values",
                self.grid_formula(),
                super::MAX_CANDIDATES
            ));
        }
        Ok(())
    }

    /// The number of candidates the grids describe, before knob sets with equal gains are
    /// merged: (barrier knobs + flatness knobs) × feedback variants, saturating.
    pub fn grid_size(&self) -> usize {
        let mut knobs = 0usize;
        for law in &self.laws {
            knobs = knobs.saturating_add(if *law == TUNABLE_LAWS[0] {
                self.kappa2_factors
                    .len()
                    .saturating_mul(self.kappa3_factors.len())
                    .saturating_mul(self.sigmas.len())
                    .saturating_mul(self.sigmas.len())
            } else {
                self.bandwidths_hz.len()
            });
        }
        // Each grid is at most 64 values, so the feedback variants are few to list.
        let feedbacks = self.feedbacks().len();
        knobs.saturating_mul(feedbacks)
    }

    /// How [`Space::grid_size`] is made, for the message that refuses it.
    fn grid_formula(&self) -> String {
        let mut parts = Vec::new();
        for law in &self.laws {
            if *law == TUNABLE_LAWS[0] {
                parts.push(format!(
                    "{} κ2 × {} κ3 × {}² σ",
                    self.kappa2_factors.len(),
                    self.kappa3_factors.len(),
                    self.sigmas.len()
                ));
            } else {
                parts.push(format!("{} bandwidths", self.bandwidths_hz.len()));
            }
        }
        let feedbacks = self.feedbacks().len();
        format!("({}) × {feedbacks} feedback variants", parts.join(" + "))
    }
}

/// The most values one grid option takes.
pub const MAX_GRID: usize = 64;

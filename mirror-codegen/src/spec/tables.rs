//! The table readers: one per `[table]` of the schema, each turning a spanned table into its
//! part of the [`DeviceSpec`], with located errors and suggestions.

use super::*;
impl Cx<'_> {
    pub(super) fn device(&mut self, root: Raw) -> Option<DeviceSpec> {
        let entries = match &root {
            Raw::Table(e) => e,
            other => {
                self.err(
                    "",
                    0..0,
                    format!("expected a TOML table, found {}", other.kind()),
                );
                return None;
            }
        };
        let rt = Tbl {
            path: String::new(),
            span: 0..0,
            entries,
        };
        self.unknown_keys(&rt, ROOT_KEYS);

        let device = self.table(&rt, "device", true);
        let (name, description) = match &device {
            Some(t) => self.device_table(t),
            None => (None, Some(String::new())),
        };
        let geometry = match self.table(&rt, "geometry", false) {
            Some(t) => self.geometry(&t),
            None => Some(Vec::new()),
        };
        let helpers = match self.table(&rt, "helpers", false) {
            Some(t) => self.helpers(&t, geometry.as_deref().unwrap_or(&[])),
            None => Some(Vec::new()),
        };
        // The drive layout: `[[electrode]]`, or the shorthand `[capacitance]` + `v_bias`.
        let layout = rt.get("electrode");
        let capacitance = match layout {
            Some((k, n)) => {
                if let Some((ck, cn)) = rt.get("capacitance") {
                    self.err(
                        "capacitance",
                        key_span(ck, cn),
                        "give either [capacitance] (with `operation.v_bias`, the shorthand) or \
                         [[electrode]] tables, not both; with [[electrode]], γ and C0 go into \
                         the amplifier electrode"
                            .into(),
                    );
                    None
                } else {
                    self.electrodes(k, n)
                }
            }
            None => self
                .table(&rt, "capacitance", true)
                .and_then(|t| self.capacitance(&t))
                .map(|c| (c, Vec::new())),
        };
        let layout_form = layout.is_some();
        let has_fixed = capacitance
            .as_ref()
            .is_none_or(|(_, e)| !layout_form || e.iter().any(|e| e.drive != Drive::Amplifier));
        let mechanics = self
            .table(&rt, "mechanics", true)
            .and_then(|t| self.mechanics(&t));
        let electrical = self
            .table(&rt, "electrical", true)
            .and_then(|t| self.electrical(&t));
        let operation = self
            .table(&rt, "operation", true)
            .and_then(|t| self.operation(&t, layout_form, has_fixed));
        let controller = self
            .table(&rt, "controller", true)
            .and_then(|t| self.controller(&t));
        let measurement = match self.table(&rt, "measurement", false) {
            Some(t) => self.measurement(&t),
            None => Some(Measurement::default()),
        };
        let observer = match self.table(&rt, "observer", false) {
            Some(t) => self.observer(&t).map(Some),
            None => Some(None),
        };
        let uncertainty = match self.table(&rt, "uncertainty", false) {
            Some(t) => self.uncertainty(&t),
            None => Some(Uncertainty::default()),
        };
        let (capacitance, electrodes) = capacitance?;
        let mut operation = operation?;
        let electrodes = if layout_form {
            operation.v_bias = electrodes
                .iter()
                .find_map(|e| match e.drive {
                    Drive::Fixed(v) => Some(v),
                    Drive::Amplifier => None,
                })
                .unwrap_or(0.0);
            electrodes
        } else {
            electrodes::shorthand(operation.v_bias)
        };
        Some(DeviceSpec {
            name: name?,
            description: description?,
            geometry: geometry?,
            helpers: helpers?,
            capacitance,
            electrodes,
            mechanics: mechanics?,
            electrical: electrical?,
            operation,
            controller: controller?,
            measurement: measurement?,
            observer: observer?,
            uncertainty: uncertainty?,
            locations: BTreeMap::new(),
        })
    }

    pub(super) fn device_table(&mut self, t: &Tbl<'_>) -> (Option<String>, Option<String>) {
        self.unknown_keys(t, DEVICE_KEYS);
        let name = match t.get("name") {
            None => {
                self.missing(t, "name", "a snake_case identifier such as `my_mirror`");
                None
            }
            Some((k, n)) => match &n.value {
                Raw::Str(s) => {
                    let path = t.key_path("name");
                    if let Some(why) = bad_module_name(s) {
                        self.err(&path, node_span(k, n), format!("device name `{s}` {why}"));
                        None
                    } else {
                        Some(s.clone())
                    }
                }
                other => {
                    self.wrong_type(&t.key_path("name"), node_span(k, n), "a string", other);
                    None
                }
            },
        };
        let description = match t.get("description") {
            None => Some(String::new()),
            Some((
                _,
                Node {
                    value: Raw::Str(s), ..
                },
            )) => Some(s.clone()),
            Some((k, n)) => {
                self.wrong_type(
                    &t.key_path("description"),
                    node_span(k, n),
                    "a string",
                    &n.value,
                );
                None
            }
        };
        (name, description)
    }

    pub(super) fn check_param_name(&mut self, t: &Tbl<'_>, k: &Key, n: &Node) -> bool {
        let path = t.key_path(&k.name);
        let span = key_span(k, n);
        if RESERVED_NAMES.contains(&k.name.as_str()) {
            let what = match k.name.as_str() {
                "theta" => "the tilt angle variable".to_owned(),
                "pi" => "the constant π".to_owned(),
                f => format!("the function `{f}` of the expression language"),
            };
            self.err(
                &path,
                span,
                format!("`{}` is reserved ({what}); choose another name", k.name),
            );
            false
        } else if !is_identifier(&k.name) {
            let why = if is_rust_keyword(&k.name) {
                "is a Rust keyword"
            } else {
                "is not an ASCII identifier ([A-Za-z_][A-Za-z0-9_]*)"
            };
            self.err(
                &path,
                span,
                format!("parameter name `{}` {why}; choose another name", k.name),
            );
            false
        } else {
            true
        }
    }

    /// Whether table `t` has at most [`MAX_NAMES`] entries (else an error at its header).
    pub(super) fn within_name_limit(&mut self, t: &Tbl<'_>) -> bool {
        if t.entries.len() <= MAX_NAMES {
            return true;
        }
        self.err(
            &t.path,
            t.span.clone(),
            format!(
                "[{}] has {} entries; the limit is {MAX_NAMES}",
                t.path,
                t.entries.len()
            ),
        );
        false
    }

    pub(super) fn geometry(&mut self, t: &Tbl<'_>) -> Option<Vec<Named<f64>>> {
        if !self.within_name_limit(t) {
            return None;
        }
        let mut out = Vec::new();
        let mut ok = true;
        for (k, n) in t.entries {
            if !self.check_param_name(t, k, n) {
                ok = false;
                continue;
            }
            let path = t.key_path(&k.name);
            if let Raw::Str(_) = n.value {
                self.err(
                    &path,
                    node_span(k, n),
                    format!(
                        "wrong type for `{path}`: geometry parameters are numbers (SI units); put expressions in [helpers]"
                    ),
                );
                ok = false;
                continue;
            }
            match self.as_number(&path, k, n, Bound::Any) {
                Some(v) => out.push(Named {
                    name: k.name.clone(),
                    value: v,
                    loc: self.lines.loc(self.src, key_span(k, n).start),
                }),
                None => ok = false,
            }
        }
        ok.then_some(out)
    }

    pub(super) fn helpers(
        &mut self,
        t: &Tbl<'_>,
        geometry: &[Named<f64>],
    ) -> Option<Vec<Named<ExprSource>>> {
        if !self.within_name_limit(t) {
            return None;
        }
        let mut out = Vec::new();
        let mut ok = true;
        for (k, n) in t.entries {
            if !self.check_param_name(t, k, n) {
                ok = false;
                continue;
            }
            let path = t.key_path(&k.name);
            if let Some(g) = geometry.iter().find(|g| g.name == k.name) {
                self.err(
                    &path,
                    key_span(k, n),
                    format!(
                        "duplicate name `{}`: already defined in [geometry] at line {}",
                        k.name, g.loc.line
                    ),
                );
                ok = false;
                continue;
            }
            if matches!(n.value, Raw::Int(_) | Raw::Float(_)) {
                self.err(
                    &path,
                    node_span(k, n),
                    format!(
                        "wrong type for `{path}`: helpers are expression strings; put numbers in [geometry]"
                    ),
                );
                ok = false;
                continue;
            }
            match self.expr(&path, k, n) {
                Some(e) => out.push(Named {
                    name: k.name.clone(),
                    value: e,
                    loc: self.lines.loc(self.src, key_span(k, n).start),
                }),
                None => ok = false,
            }
        }
        ok.then_some(out)
    }

    /// `[capacitance]`, or the amplifier electrode's γ, C0 and `normalize` (whose table's
    /// keys are checked by its own reader).
    pub(super) fn capacitance(&mut self, t: &Tbl<'_>) -> Option<Capacitance> {
        if t.path == "capacitance" {
            self.unknown_keys(t, CAPACITANCE_KEYS);
        }
        let gamma = match t.get("gamma") {
            None => {
                self.missing(t, "gamma", "the scaling γ(θ) as an expression string");
                None
            }
            Some((k, n)) => self.expr(&t.key_path("gamma"), k, n),
        };
        let c0 = match t.get("c0") {
            None => {
                self.missing(t, "c0", "C0 in F, a number or an expression string");
                None
            }
            Some((k, n)) => match &n.value {
                Raw::Str(_) => self.expr(&t.key_path("c0"), k, n).map(C0Spec::Expr),
                Raw::Int(_) | Raw::Float(_) => self
                    .as_number(&t.key_path("c0"), k, n, Bound::Positive)
                    .map(C0Spec::Value),
                other => {
                    self.wrong_type(
                        &t.key_path("c0"),
                        node_span(k, n),
                        "a number (F) or an expression string",
                        other,
                    );
                    None
                }
            },
        };
        let normalize = match t.get("normalize") {
            None => Some(false),
            Some((
                _,
                Node {
                    value: Raw::Bool(b),
                    ..
                },
            )) => Some(*b),
            Some((k, n)) => {
                self.wrong_type(
                    &t.key_path("normalize"),
                    node_span(k, n),
                    "a boolean",
                    &n.value,
                );
                None
            }
        };
        Some(Capacitance {
            gamma: gamma?,
            c0: c0?,
            normalize: normalize?,
        })
    }

    pub(super) fn mechanics(&mut self, t: &Tbl<'_>) -> Option<Mechanics> {
        self.unknown_keys(t, MECHANICS_KEYS);
        let k = self.number(t, "k", Bound::Positive, "stiffness in N·m/rad");
        let inertia = self.one_of(
            t,
            "omega_n",
            "j",
            Bound::Positive,
            Bound::Positive,
            "the inertia",
        );
        let damping = self.one_of(
            t,
            "zeta",
            "b",
            Bound::NonNegative,
            Bound::NonNegative,
            "the damping",
        );
        let (k, (given_j, iv), (given_b, dv)) = (k?, inertia?, damping?);
        let (j, omega_n) = if given_j {
            (iv, (k / iv).sqrt())
        } else {
            (k / (iv * iv), iv)
        };
        let (b, zeta) = if given_b {
            (dv, dv / (2.0 * j * omega_n))
        } else {
            (2.0 * dv * omega_n * j, dv)
        };
        let derived = [("j", j), ("omega_n", omega_n), ("b", b), ("zeta", zeta)];
        let mut ok = true;
        for (name, v) in derived {
            if !v.is_finite() || v.abs() > MAX_MAGNITUDE {
                self.err(
                    &t.key_path(name),
                    t.span.clone(),
                    format!("derived `{}` = {v:e} is out of range", t.key_path(name)),
                );
                ok = false;
            }
        }
        ok.then_some(Mechanics {
            k,
            j,
            b,
            omega_n,
            zeta,
            inertia_input: if given_j {
                InertiaInput::J
            } else {
                InertiaInput::OmegaN
            },
            damping_input: if given_b {
                DampingInput::B
            } else {
                DampingInput::Zeta
            },
        })
    }

    pub(super) fn electrical(&mut self, t: &Tbl<'_>) -> Option<Electrical> {
        self.unknown_keys(t, ELECTRICAL_KEYS);
        let r = self.number(t, "r", Bound::Positive, "amplifier output resistance in Ω");
        let cp = self.number(t, "cp", Bound::NonNegative, "parallel capacitance in F");
        Some(Electrical { r: r?, cp: cp? })
    }

    /// An angle given in rad under `name` or in degrees under `name_deg`, exactly one.
    pub(super) fn angle(&mut self, t: &Tbl<'_>, name: &str) -> Option<(f64, String, Range<usize>)> {
        let deg = format!("{name}_deg");
        let what = format!("the angle {name}");
        let (is_deg, v) = self.one_of(t, name, &deg, Bound::Any, Bound::Any, &what)?;
        let used = if is_deg { deg.as_str() } else { name };
        let (k, n) = t.get(used)?;
        let span = node_span(k, n);
        let path = t.key_path(used);
        let rad = if is_deg { v.to_radians() } else { v };
        if rad.abs() >= std::f64::consts::FRAC_PI_2 {
            let hint = if is_deg {
                String::new()
            } else {
                format!("; if {v} is in degrees, write `{deg} = {v}`")
            };
            self.err(
                &path,
                span,
                format!(
                    "`{path}` = {v} is outside (-90°, 90°) (angles are in rad unless the key ends in `_deg`){hint}"
                ),
            );
            return None;
        }
        Some((rad, path, span))
    }

    /// `[operation]`; in an `[[electrode]]` layout (`layout`) the bias is the fixed
    /// electrode's `voltage`, and without a fixed electrode (`has_fixed` false) the range
    /// may exclude θ = 0 (it must: there V_ap = 0 and the drive gain vanishes).
    pub(super) fn operation(
        &mut self,
        t: &Tbl<'_>,
        layout: bool,
        has_fixed: bool,
    ) -> Option<Operation> {
        self.unknown_keys(t, OPERATION_KEYS);
        let v_bias = if !layout {
            self.number(t, "v_bias", Bound::NonNegative, "bias voltage in V")
        } else if let Some((k, n)) = t.get("v_bias") {
            self.err(
                &t.key_path("v_bias"),
                key_span(k, n),
                "with [[electrode]] tables the bias is the fixed electrode's `voltage`; \
                 `operation.v_bias` belongs to the [capacitance] shorthand"
                    .into(),
            );
            None
        } else {
            Some(0.0)
        };
        let lo = self.angle(t, "theta_min");
        let hi = self.angle(t, "theta_max");
        let (v_bias, (lo, lo_path, lo_span), (hi, hi_path, hi_span)) = (v_bias?, lo?, hi?);
        let mut ok = true;
        if lo >= hi {
            self.err(
                &hi_path,
                hi_span.clone(),
                format!("`{lo_path}` must be less than `{hi_path}` (θ_min = {lo} rad, θ_max = {hi} rad)"),
            );
            ok = false;
        } else {
            if lo > 0.0 && has_fixed {
                self.err(
                    &lo_path,
                    lo_span,
                    format!(
                        "`{lo_path}` must be <= 0: the flat position θ = 0 must lie inside [θ_min, θ_max]"
                    ),
                );
                ok = false;
            }
            if hi <= 0.0 {
                self.err(
                    &hi_path,
                    hi_span,
                    format!(
                        "`{hi_path}` must be > 0: the flat position θ = 0 must lie inside [θ_min, θ_max] and the positive electrode must tilt the mirror"
                    ),
                );
                ok = false;
            }
        }
        ok.then_some(Operation {
            v_bias,
            theta_min: lo,
            theta_max: hi,
        })
    }

    pub(super) fn controller(&mut self, t: &Tbl<'_>) -> Option<Controller> {
        self.unknown_keys(t, CONTROLLER_KEYS);
        let kappa = self.array::<3>(
            t,
            "kappa",
            Bound::Positive,
            Some("[κ1 rad, κ2 rad/s, κ3 V²]"),
        );
        let k = self.array::<3>(t, "k", Bound::Positive, Some("[k1, k2, k3]"));
        let sigma = self.array::<2>(t, "sigma", Bound::Open01, None);
        let c = self.array::<3>(t, "c", Bound::Positive, None);
        let law = self.law_name(t);
        let bandwidth_hz = match t.get("bandwidth_hz") {
            None => Some(None),
            Some((k, n)) => self
                .as_number(&t.key_path("bandwidth_hz"), k, n, Bound::Positive)
                .map(Some),
        };
        let adaptation = self.adaptation(t, law);
        let sample_rate_hz = match t.get("sample_rate_hz") {
            None => Some(None),
            Some((k, n)) => self
                .as_number(&t.key_path("sample_rate_hz"), k, n, Bound::Positive)
                .map(Some),
        };
        let backstepping = matches!(law, Some("barrier_backstepping" | "adaptive_barrier"));
        if backstepping && t.get("sigma").is_none() && t.get("c").is_none() {
            self.err(
                &t.key_path("sigma"),
                t.span.clone(),
                format!(
                    "missing gains in {}: give `sigma = [σ1, σ2]` for gain synthesis, explicit `c = [c1, c2, c3]`, or both",
                    t.display()
                ),
            );
            return None;
        }
        Some(Controller {
            kappa: kappa??,
            k: k??,
            sigma: sigma?,
            c: c?,
            law: law?,
            bandwidth_hz: bandwidth_hz?,
            adaptation: adaptation?,
            sample_rate_hz: sample_rate_hz?,
        })
    }

    /// `[controller] law`, one of the registered laws (the paper's when absent).
    pub(super) fn law_name(&mut self, t: &Tbl<'_>) -> Option<&'static str> {
        let names: Vec<&'static str> = crate::law::laws().iter().map(|l| l.name()).collect();
        match t.get("law") {
            None => Some(names[0]),
            Some((
                _,
                Node {
                    value: Raw::Str(s),
                    span,
                    ..
                },
            )) => {
                if let Some(n) = names.iter().find(|n| **n == s.as_str()) {
                    return Some(n);
                }
                let hint = match did_you_mean(s, &names) {
                    Some(m) => format!("did you mean `{m}`?"),
                    None => format!(
                        "known laws: {} (`mirror laws` lists them)",
                        names
                            .iter()
                            .map(|n| format!("`{n}`"))
                            .collect::<Vec<_>>()
                            .join(", ")
                    ),
                };
                self.err(
                    &t.key_path("law"),
                    span.clone().unwrap_or(0..0),
                    format!("unknown control law `{s}`; {hint}"),
                );
                None
            }
            Some((k, n)) => {
                self.wrong_type(&t.key_path("law"), node_span(k, n), "a string", &n.value);
                None
            }
        }
    }

    /// `[measurement] states`, a non-empty list of distinct plant state names that includes θ.
    pub(super) fn measurement(&mut self, t: &Tbl<'_>) -> Option<Measurement> {
        self.unknown_keys(t, MEASUREMENT_KEYS);
        let path = t.key_path("states");
        let (k, n) = match t.get("states") {
            None => {
                self.missing(
                    t,
                    "states",
                    "the measured states, e.g. `[\"theta\", \"vap\"]`",
                );
                return None;
            }
            Some(kn) => kn,
        };
        self.note(&path, k, n);
        let items = match &n.value {
            Raw::Array(items) => items,
            other => {
                self.wrong_type(&path, node_span(k, n), "an array of state names", other);
                return None;
            }
        };
        let mut states = [false; 3];
        let mut ok = true;
        for item in items {
            let span = item.span.clone().unwrap_or_else(|| node_span(k, n));
            match &item.value {
                Raw::Str(s) => match STATE_NAMES.iter().position(|m| *m == s.as_str()) {
                    Some(i) if states[i] => {
                        self.err(&path, span, format!("state `{s}` is listed twice"));
                        ok = false;
                    }
                    Some(i) => states[i] = true,
                    None => {
                        let hint = match did_you_mean(s, &STATE_NAMES) {
                            Some(m) => format!("did you mean `{m}`?"),
                            None => "the states are `theta`, `omega` and `vap`".to_string(),
                        };
                        self.err(&path, span, format!("unknown state `{s}`; {hint}"));
                        ok = false;
                    }
                },
                other => {
                    self.wrong_type(&path, span, "a state name (a string)", other);
                    ok = false;
                }
            }
        }
        if ok && !states[0] {
            self.err(
                &path,
                node_span(k, n),
                "θ must be measured (`\"theta\"` in `measurement.states`): no observer here \
                 reconstructs the tilt from the other states"
                    .to_string(),
            );
            ok = false;
        }
        if ok && !states[2] {
            self.err(
                &path,
                node_span(k, n),
                "V_ap must be measured (`\"vap\"` in `measurement.states`): the laws cancel \
                 the electrostatic torque, which needs the applied voltage"
                    .to_string(),
            );
            ok = false;
        }
        let mut noise = [None; 3];
        for (i, key) in ["noise_theta", "noise_omega", "noise_vap"]
            .iter()
            .enumerate()
        {
            if let Some((k, n)) = t.get(key) {
                match self.as_number(&t.key_path(key), k, n, Bound::NonNegative) {
                    Some(v) if i == 1 && v > 0.0 && ok && !states[1] => {
                        self.err(
                            &t.key_path(key),
                            node_span(k, n),
                            "noise on ω, which is not measured: list `\"omega\"` in \
                             `measurement.states`, or drop the key"
                                .to_string(),
                        );
                        ok = false;
                    }
                    Some(v) => noise[i] = Some(v),
                    None => ok = false,
                }
            }
        }
        ok.then_some(Measurement { states, noise })
    }

    /// `[observer]`: `kind` (required) and `bandwidth_hz`.
    pub(super) fn observer(&mut self, t: &Tbl<'_>) -> Option<Observer> {
        self.unknown_keys(t, OBSERVER_KEYS);
        let names: Vec<&'static str> = ObserverKind::ALL.iter().map(|(n, _)| *n).collect();
        let kind = match t.get("kind") {
            None => {
                self.missing(t, "kind", "`high_gain` or `extended_state`");
                None
            }
            Some((
                k,
                n @ Node {
                    value: Raw::Str(s),
                    span,
                },
            )) => match ObserverKind::ALL.iter().find(|(n, _)| *n == s.as_str()) {
                Some((_, kind)) => {
                    self.note(&t.key_path("kind"), k, n);
                    Some(*kind)
                }
                None => {
                    let hint = match did_you_mean(s, &names) {
                        Some(m) => format!("did you mean `{m}`?"),
                        None => "the kinds are `high_gain` and `extended_state`".to_string(),
                    };
                    self.err(
                        &t.key_path("kind"),
                        span.clone().unwrap_or(0..0),
                        format!("unknown observer kind `{s}`; {hint}"),
                    );
                    None
                }
            },
            Some((k, n)) => {
                self.wrong_type(&t.key_path("kind"), node_span(k, n), "a string", &n.value);
                None
            }
        };
        let bandwidth_hz = match t.get("bandwidth_hz") {
            None => Some(None),
            Some((k, n)) => self
                .as_number(&t.key_path("bandwidth_hz"), k, n, Bound::Positive)
                .map(Some),
        };
        Some(Observer {
            kind: kind?,
            bandwidth_hz: bandwidth_hz?,
        })
    }
}

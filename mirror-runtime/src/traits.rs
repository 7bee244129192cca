//! The contracts between generated (or interpreted) device code and the runtime.
//!
//! State convention everywhere: `x = [θ, ω, V_ap]` in rad, rad/s and V. The reference is
//! `yd = [y_d, ẏ_d, ÿ_d, y_d‴]` in rad, rad/s, rad/s², rad/s³.

/// Plant right-hand side, model (7) of the paper: `dx/dt = f(x, V_sp)`.
pub trait Plant<T = f64> {
    /// Time derivative of `x = [θ, ω, V_ap]` for the amplifier command `V_sp = u + V_B`.
    fn rhs(&self, x: &[T; 3], v_sp: T) -> [T; 3];
    /// The constant bias voltage V_B on the negative electrode, in V.
    fn bias(&self) -> T;
    /// The exact Jacobian of [`Plant::rhs`] at `(x, v_sp)`, when the implementor has one;
    /// `None` (the default) makes integrators use finite differences.
    fn jacobian(&self, _x: &[T; 3], _v_sp: T) -> Option<PlantJacobian<T>> {
        None
    }
}

/// ∂ẋ/∂(θ, ω, V_ap, V_sp) of the plant: row i is ẋ_i, columns θ, ω, V_ap and V_sp.
pub type PlantJacobian<T = f64> = [[T; 4]; 3];

/// The partial derivatives of a controller's u, for the closed-loop Jacobian.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ControlGradient<T = f64> {
    /// u itself (V), as [`Controller::control`] gives it.
    pub u: T,
    /// ∂u/∂(θ, ω, V_ap) (0 for a state the law does not read).
    pub du_dx: [T; 3],
    /// ∂u/∂(y_d, ẏ_d, ÿ_d, y_d‴).
    pub du_dyd: [T; 4],
}

/// What one controller evaluation returns: the control and its internal signals.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ControlOutput<T = f64> {
    /// Actuation control u of (21), in V; the amplifier receives `V_sp = u + V_B`.
    pub u: T,
    /// Backstepping errors `[z1, z2, z3]` (rad, rad/s, V²).
    pub z: [T; 3],
    /// Second virtual control α2 of (15), in V²; `√α2` is the V_ap that makes z3 = 0.
    pub alpha2: T,
}

/// The backstepping–barrier controller of section 3.
pub trait Controller<T = f64> {
    /// Evaluates u, z and α2 for the measured state and the reference derivatives.
    fn control(&self, x: &[T; 3], yd: &[T; 4]) -> ControlOutput<T>;
    /// The barrier bounds `[κ1, κ2, κ3]` (rad, rad/s, V²).
    fn kappa(&self) -> [T; 3];
    /// The exact gradient of u at `(x, yd)`, when the implementor has one; `None` (the
    /// default) makes integrators use finite differences.
    fn gradient(&self, _x: &[T; 3], _yd: &[T; 4]) -> Option<ControlGradient<T>> {
        None
    }
}

/// A reference trajectory with derivatives up to the third.
pub trait Reference {
    /// `[y_d, ẏ_d, ÿ_d, y_d‴]` at time `t` (s).
    fn eval(&self, t: f64) -> [f64; 4];
}

//! The adaptive Rosenbrock stepper for stiff systems (exact or finite-difference Jacobian):
//! RODAS4 and Steinebach's Rodas4P, Rodas4P2 and Rodas5P ([`RodasMethod`]), one stage loop
//! over their tableaus in rodas.f's transformed form, its stage linear algebra in nalgebra's
//! statically sized `SMatrix`/`SVector`.

use nalgebra::{Const, DimMin, SMatrix, SVector, LU};

use super::dp45::{Dp45Options, StepInfo};
use super::{all_finite, hermite, IntegrateError, Jacobian, Stats, Stepper};

// RODAS4 (Hairer & Wanner, Solving ODEs II, §IV.7, method 1 of the published code `rodas.f`):
// 6 stages, order 4 with an embedded order-3 estimate, L-stable and stiffly accurate.
const R_GAMMA: f64 = 0.25;
const R_C: [f64; 4] = [0.386, 0.21, 0.63, 1.0];
#[allow(clippy::excessive_precision)] // the digits as published in rodas.f
const R_D: [f64; 4] = [0.25, -0.1043, 0.1035, -0.3620000000000023e-01];
#[allow(clippy::excessive_precision)] // the digits as published in rodas.f
const R_A: [[f64; 5]; 5] = [
    [0.1544e+01, 0.0, 0.0, 0.0, 0.0],
    [0.9466785280815826, 0.2557011698983284, 0.0, 0.0, 0.0],
    [
        0.3314825187068521e+01,
        0.2896124015972201e+01,
        0.9986419139977817,
        0.0,
        0.0,
    ],
    [
        0.1221224509226641e+01,
        0.6019134481288629e+01,
        0.1253708332932087e+02,
        -0.6878860361058950,
        0.0,
    ],
    // Stage 6 evaluates at y + Σ a5j k_j + k5.
    [
        0.1221224509226641e+01,
        0.6019134481288629e+01,
        0.1253708332932087e+02,
        -0.6878860361058950,
        1.0,
    ],
];
#[allow(clippy::excessive_precision)] // the digits as published in rodas.f
const R_CC: [[f64; 5]; 5] = [
    [-0.56688e+01, 0.0, 0.0, 0.0, 0.0],
    [-0.2430093356833875e+01, -0.2063599157091915, 0.0, 0.0, 0.0],
    [
        -0.1073529058151375,
        -0.9594562251023355e+01,
        -0.2047028614809616e+02,
        0.0,
        0.0,
    ],
    [
        0.7496443313967647e+01,
        -0.1024680431464352e+02,
        -0.3399990352819905e+02,
        0.1170890893206160e+02,
        0.0,
    ],
    [
        0.8083246795921522e+01,
        -0.7981132988064893e+01,
        -0.3152159432874371e+02,
        0.1631930543123136e+02,
        -0.6058818238834054e+01,
    ],
];

/// The most stages of a tableau (Rodas5P's 8).
const MAX_STAGES: usize = 8;

/// A stiffly accurate Rosenbrock method in rodas.f's transformed form (Hairer & Wanner II,
/// §IV.7, (7.25)), as OrdinaryDiffEq.jl stores it: stage i solves
/// `(I/(γh) − J) k_i = f(t + α_i h, y + Σ_{j<i} a_ij k_j) + Σ_{j<i} (C_ij/h) k_j + h d_i ∂f/∂t`,
/// the solution is the last stage's argument plus its k (`y + Σ a_sj k_j + k_s`) and the
/// embedded estimate's difference is `k_s`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct Tableau {
    /// Number of stages s (≤ [`MAX_STAGES`]).
    pub(super) stages: usize,
    /// Order of the solution (the embedded one is one lower).
    pub(super) order: u32,
    /// The diagonal γ.
    pub(super) gamma: f64,
    /// `a_ij` (row i: stage i's argument), zero on and above the diagonal.
    pub(super) a: [[f64; MAX_STAGES]; MAX_STAGES],
    /// `C_ij`, zero on and above the diagonal.
    pub(super) c: [[f64; MAX_STAGES]; MAX_STAGES],
    /// The nodes α_i.
    pub(super) nodes: [f64; MAX_STAGES],
    /// `d_i = γ_i`, the row sums of the untransformed Γ.
    pub(super) d: [f64; MAX_STAGES],
    /// Dense output: `q_r = Σ_i h_ri k_i` and
    /// `y(t₀ + θh) = (1−θ)y₀ + θ(y₁ + (1−θ)(q₀ + θ(q₁ + θq₂)))`.
    pub(super) h: [[f64; MAX_STAGES]; 3],
    /// Rows of `h` in use; 0: the cubic Hermite interpolant instead.
    pub(super) dense_rows: usize,
}

/// RODAS4 from rodas.f's digits above (dense output: cubic Hermite, as before).
const fn rodas4() -> Tableau {
    let mut a = [[0.0; MAX_STAGES]; MAX_STAGES];
    let mut c = [[0.0; MAX_STAGES]; MAX_STAGES];
    let mut i = 1;
    while i < 6 {
        let mut j = 0;
        while j < i {
            a[i][j] = R_A[i - 1][j];
            c[i][j] = R_CC[i - 1][j];
            j += 1;
        }
        i += 1;
    }
    Tableau {
        stages: 6,
        order: 4,
        gamma: R_GAMMA,
        a,
        c,
        nodes: [0.0, R_C[0], R_C[1], R_C[2], R_C[3], R_C[3], 0.0, 0.0],
        d: [R_D[0], R_D[1], R_D[2], R_D[3], 0.0, 0.0, 0.0, 0.0],
        h: [[0.0; MAX_STAGES]; 3],
        dense_rows: 0,
    }
}

// Rodas4P (Steinebach 1995), Rodas4P2 (Steinebach 2020) and Rodas5P (Steinebach 2023, BIT
// 63:27), with their dense-output matrices H, as OrdinaryDiffEq.jl has them: SciML/
// OrdinaryDiffEq.jl at commit b211787f7b18d3c5391121bd8c9e2d5fee54efee,
// lib/OrdinaryDiffEqRosenbrockTableaus/src/rosenbrock_tableaus.jl (RODAS4P*, RODAS4P2*) and
// lib/OrdinaryDiffEqRosenbrock/src/rosenbrock_tableaus.jl (RODAS5P*); extracted by script
// (rows padded with zeros to MAX_STAGES), and every entry equal to the named coefficients
// of the author's own commit 000230a3e53a445a22c090aff9148430367a0a74 (G. Steinebach,
// 2022, src/tableaus/rosenbrock_tableaus.jl). The tests check their order conditions.
#[rustfmt::skip]
const RODAS4P_A: [[f64; MAX_STAGES]; MAX_STAGES] = [
    [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [3.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [1.831036793486759, 0.4955183967433795, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [2.304376582692669, -0.05249275245743001, -1.176798761832782, 0.0, 0.0, 0.0, 0.0, 0.0],
    [-7.170454962423024, -4.741636671481785, -16.31002631330971, -1.062004044111401, 0.0, 0.0, 0.0, 0.0],
    [-7.170454962423024, -4.741636671481785, -16.31002631330971, -1.062004044111401, 1.0, 0.0, 0.0, 0.0],
    [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
];
#[rustfmt::skip]
const RODAS4P_C: [[f64; MAX_STAGES]; MAX_STAGES] = [
    [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [-12.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [-8.791795173947035, -2.207865586973518, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [10.81793056857153, 6.780270611428266, 19.5348594464241, 0.0, 0.0, 0.0, 0.0, 0.0],
    [34.19095006749676, 15.49671153725963, 54.7476087596413, 14.16005392148534, 0.0, 0.0, 0.0, 0.0],
    [34.62605830930532, 15.30084976114473, 56.99955578662667, 18.40807009793095, -5.714285714285717, 0.0, 0.0, 0.0],
    [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
];
#[rustfmt::skip]
const RODAS4P_NODES: [f64; MAX_STAGES] = [0.0, 0.75, 0.21, 0.63, 1.0, 1.0, 0.0, 0.0];
#[rustfmt::skip]
const RODAS4P_D: [f64; MAX_STAGES] = [0.25, -0.5, -0.023504, -0.0362, 0.0, 0.0, 0.0, 0.0];
#[rustfmt::skip]
const RODAS4P_H: [[f64; MAX_STAGES]; 3] = [
    [25.09876703708589, 11.62013104361867, 28.49148307714626, -5.664021568594133, 0.0, 0.0, 0.0, 0.0],
    [1.638054557396973, -0.7373619806678748, 8.47791821923899, 15.9925314877952, -1.882352941176471, 0.0, 0.0, 0.0],
    [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
];
#[rustfmt::skip]
const RODAS4P2_A: [[f64; MAX_STAGES]; MAX_STAGES] = [
    [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [3.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [0.906377755268814, -0.189707390391685, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [3.758617027739064, 1.161741776019525, -0.849258085312803, 0.0, 0.0, 0.0, 0.0, 0.0],
    [7.089566927282776, 4.573591406461604, -8.423496976860259, -0.959280113459775, 0.0, 0.0, 0.0, 0.0],
    [7.089566927282776, 4.573591406461604, -8.423496976860259, -0.959280113459775, 1.0, 0.0, 0.0, 0.0],
    [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
];
#[rustfmt::skip]
const RODAS4P2_C: [[f64; MAX_STAGES]; MAX_STAGES] = [
    [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [-12.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [-6.354581592719008, 0.338972550544623, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [-8.575016317114033, -7.606483992117508, 12.22499765012482, 0.0, 0.0, 0.0, 0.0, 0.0],
    [-5.888975457523102, -8.15739661784182, 24.805546872612922, 12.79040151279698, 0.0, 0.0, 0.0, 0.0],
    [-4.408651676063871, -6.692003137674639, 24.625568527593117, 16.627521966636085, -5.714285714285718, 0.0, 0.0, 0.0],
    [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
];
#[rustfmt::skip]
const RODAS4P2_NODES: [f64; MAX_STAGES] = [0.0, 0.75, 0.321448134013046, 0.519745732277726, 1.0, 1.0, 0.0, 0.0];
#[rustfmt::skip]
const RODAS4P2_D: [f64; MAX_STAGES] = [0.25, -0.5, -0.189532918363016, 0.085612108792769, 0.0, 0.0, 0.0, 0.0];
#[rustfmt::skip]
const RODAS4P2_H: [[f64; MAX_STAGES]; 3] = [
    [-5.323528268423303, -10.042123754867493, 17.175254928256965, -5.079931171878093, -0.016185991706112, 0.0, 0.0, 0.0],
    [6.984505741529879, 6.914061169603662, -0.849178943070653, 18.104410789349338, -3.516963011559032, 0.0, 0.0, 0.0],
    [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
];
#[rustfmt::skip]
const RODAS5P_A: [[f64; MAX_STAGES]; MAX_STAGES] = [
    [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [3.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [2.849394379747939, 0.45842242204463923, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [-6.954028509809101, 2.489845061869568, -10.358996098473584, 0.0, 0.0, 0.0, 0.0, 0.0],
    [2.8029986275628964, 0.5072464736228206, -0.3988312541770524, -0.04721187230404641, 0.0, 0.0, 0.0, 0.0],
    [-7.502846399306121, 2.561846144803919, -11.627539656261098, -0.18268767659942256, 0.030198172008377946, 0.0, 0.0, 0.0],
    [-7.502846399306121, 2.561846144803919, -11.627539656261098, -0.18268767659942256, 0.030198172008377946, 1.0, 0.0, 0.0],
    [-7.502846399306121, 2.561846144803919, -11.627539656261098, -0.18268767659942256, 0.030198172008377946, 1.0, 1.0, 0.0],
];
#[rustfmt::skip]
const RODAS5P_C: [[f64; MAX_STAGES]; MAX_STAGES] = [
    [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [-14.155112264123755, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [-17.97296035885952, -2.859693295451294, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [147.12150275711716, -1.41221402718213, 71.68940251302358, 0.0, 0.0, 0.0, 0.0, 0.0],
    [165.43517024871676, -0.4592823456491126, 42.90938336958603, -5.961986721573306, 0.0, 0.0, 0.0, 0.0],
    [24.854864614690072, -3.0009227002832186, 47.4931110020768, 5.5814197821558125, -0.6610691825249471, 0.0, 0.0, 0.0],
    [30.91273214028599, -3.1208243349937974, 77.79954646070892, 34.28646028294783, -19.097331116725623, -28.087943162872662, 0.0, 0.0],
    [37.80277123390563, -3.2571969029072276, 112.26918849496327, 66.9347231244047, -40.06618937091002, -54.66780262877968, -9.48861652309627, 0.0],
];
#[rustfmt::skip]
const RODAS5P_NODES: [f64; MAX_STAGES] = [0.0, 0.6358126895828704, 0.4095798393397535, 0.9769306725060716, 0.4288403609558664, 1.0, 1.0, 1.0];
#[rustfmt::skip]
const RODAS5P_D: [f64; MAX_STAGES] = [0.21193756319429014, -0.42387512638858027, -0.3384627126235924, 1.8046452872882734, 2.325825639765069, 0.0, 0.0, 0.0];
#[rustfmt::skip]
const RODAS5P_H: [[f64; MAX_STAGES]; 3] = [
    [25.948786856663858, -2.5579724845846235, 10.433815404888879, -2.3679251022685204, 0.524948541321073, 1.1241088310450404, 0.4272876194431874, -0.17202221070155493],
    [-9.91568850695171, -0.9689944594115154, 3.0438037242978453, -24.495224566215796, 20.176138334709044, 15.98066361424651, -6.789040303419874, -6.710236069923372],
    [11.419903575922262, 2.8879645146136994, 72.92137995996029, 80.12511834622643, -52.072871366152654, -59.78993625266729, -0.15582684282751913, 4.883087185713722],
];

const RODAS4_TABLEAU: Tableau = rodas4();
const RODAS4P_TABLEAU: Tableau = Tableau {
    stages: 6,
    order: 4,
    gamma: 0.25,
    a: RODAS4P_A,
    c: RODAS4P_C,
    nodes: RODAS4P_NODES,
    d: RODAS4P_D,
    h: RODAS4P_H,
    dense_rows: 2,
};
const RODAS4P2_TABLEAU: Tableau = Tableau {
    stages: 6,
    order: 4,
    gamma: 0.25,
    a: RODAS4P2_A,
    c: RODAS4P2_C,
    nodes: RODAS4P2_NODES,
    d: RODAS4P2_D,
    h: RODAS4P2_H,
    dense_rows: 2,
};
const RODAS5P_TABLEAU: Tableau = Tableau {
    stages: 8,
    order: 5,
    gamma: 0.21193756319429014,
    a: RODAS5P_A,
    c: RODAS5P_C,
    nodes: RODAS5P_NODES,
    d: RODAS5P_D,
    h: RODAS5P_H,
    dense_rows: 3,
};

/// The Rosenbrock methods of [`Rodas`]: all stiffly accurate and L-stable, with an embedded
/// estimate of one order lower.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum RodasMethod {
    /// RODAS4 (Hairer & Wanner, rodas.f): 6 stages, order 4(3); cubic Hermite dense output.
    #[default]
    Rodas4,
    /// Rodas4P (Steinebach 1995): 6 stages, order 4(3), built against the order reduction
    /// of RODAS4 on stiff forced (Prothero–Robinson) problems; its own dense output.
    Rodas4P,
    /// Rodas4P2 (Steinebach 2020): Rodas4P with improved coefficients and dense output.
    Rodas4P2,
    /// Rodas5P (Steinebach 2023): 8 stages, order 5(4), no Prothero–Robinson order
    /// reduction, fourth-order dense output.
    Rodas5P,
}

impl RodasMethod {
    /// Its tableau.
    pub(super) const fn tableau(self) -> &'static Tableau {
        match self {
            RodasMethod::Rodas4 => &RODAS4_TABLEAU,
            RodasMethod::Rodas4P => &RODAS4P_TABLEAU,
            RodasMethod::Rodas4P2 => &RODAS4P2_TABLEAU,
            RodasMethod::Rodas5P => &RODAS5P_TABLEAU,
        }
    }

    /// Number of stages (right-hand-side evaluations per trial step, the first reused from
    /// the previous step's end).
    pub const fn stages(self) -> usize {
        self.tableau().stages
    }

    /// Order of the solution.
    pub const fn order(self) -> u32 {
        self.tableau().order
    }
}

/// The LU factors (partial pivoting, nalgebra's `SMatrix::lu`) of RODAS's stage matrix
/// `I/(γh) − J`; `None` when an entry is not finite or the matrix is singular.
pub(super) fn stage_lu<const N: usize>(
    jac: &SMatrix<f64, N, N>,
    gamma_h: f64,
) -> Option<LU<f64, Const<N>, Const<N>>>
where
    Const<N>: DimMin<Const<N>, Output = Const<N>>,
{
    let e = SMatrix::<f64, N, N>::from_diagonal_element(1.0 / gamma_h) - jac;
    if !e.iter().all(|v| v.is_finite()) {
        return None;
    }
    let lu = e.lu();
    lu.is_invertible().then_some(lu)
}

/// Adaptive Rosenbrock stepper for stiff systems: RODAS4 by default ([`Rodas::new`]), or any
/// [`RodasMethod`] ([`Rodas::with_method`]); all L-stable and stiffly accurate, with an exact
/// Jacobian when the caller has one ([`Rodas::step_with_jacobian`]), else a
/// finite-difference one.
///
/// Each step solves s linear systems (s: the method's stages, 6 or 8) with `I/(γh) − J`,
/// one LU factorisation (nalgebra's, on a statically sized `SMatrix<f64, N, N>`) per trial
/// step, and evaluates the right-hand side s times. Without an exact Jacobian, `J = ∂f/∂y`
/// and `∂f/∂t` are forward differences at the step's start, recomputed once per accepted
/// step and reused by rejected trials: column j steps `y_j` by `δ_j = √ε·max(|y_j|,
/// atol_j/rtol)` (rounded so that `y_j + δ_j − y_j` is exact), the time by `√ε·max(|t|, h)`;
/// that is N + 1 RHS evaluations, counted in [`Stats::rhs_evals`] and once in
/// [`Stats::jacobian_evals`]. `f(t_new, y_new)` of an accepted step is the next step's first
/// stage. The dense output is the cubic Hermite interpolant for RODAS4 (third order, as
/// RODAS's own) and the method's own (stiffly accurate) interpolant for the others, or
/// Hermite for them too ([`Rodas::with_hermite_dense`]).
///
/// Step control uses the options of [`Dp45Options`] (tolerances, `h_init`, `h_min`,
/// `h_max`, `max_steps`, `safety`, `fac_min`, `fac_max`; `beta` is not used): the error
/// estimate is the embedded difference in the same weighted RMS norm, and the new step is
/// `h·clamp(safety·err^(−1/p), fac_min, fac_max)` (p: the method's order).
#[derive(Clone, Debug)]
pub struct Rodas<const N: usize> {
    opts: Dp45Options<N>,
    method: RodasMethod,
    hermite: bool,
    t: f64,
    y: [f64; N],
    f0: [f64; N],
    have_f0: bool,
    h: f64,
    rejected_last: bool,
    stats: Stats,
    // Dense output of the last accepted step: Hermite data at both ends, and the method's
    // interpolation coefficients q_r.
    t_old: f64,
    y_old: [f64; N],
    f_old: [f64; N],
    q: [[f64; N]; 3],
}

impl<const N: usize> Rodas<N>
where
    Const<N>: DimMin<Const<N>, Output = Const<N>>,
{
    /// A RODAS4 stepper at `(t0, y0)` with the given options.
    pub fn new(opts: Dp45Options<N>, t0: f64, y0: [f64; N]) -> Self {
        Self::with_method(RodasMethod::Rodas4, opts, t0, y0)
    }

    /// A stepper of `method` at `(t0, y0)` with the given options.
    pub fn with_method(method: RodasMethod, opts: Dp45Options<N>, t0: f64, y0: [f64; N]) -> Self {
        Self {
            opts,
            method,
            hermite: method.tableau().dense_rows == 0,
            t: t0,
            y: y0,
            f0: [0.0; N],
            have_f0: false,
            h: opts.h_init.filter(|h| *h > 0.0).unwrap_or(0.0),
            rejected_last: false,
            stats: Stats::default(),
            t_old: t0,
            y_old: y0,
            f_old: [0.0; N],
            q: [[0.0; N]; 3],
        }
    }

    /// The method.
    pub fn method(&self) -> RodasMethod {
        self.method
    }

    /// The same stepper with the cubic Hermite dense output (`true`, RODAS4's) or the
    /// method's own (`false`; RODAS4 has none and keeps Hermite). Either serves the same
    /// steps: only [`Rodas::dense`] changes.
    pub fn with_hermite_dense(mut self, hermite: bool) -> Self {
        self.hermite = hermite || self.method.tableau().dense_rows == 0;
        self
    }

    /// Whether [`Rodas::dense`] is the cubic Hermite interpolant.
    pub fn hermite_dense(&self) -> bool {
        self.hermite
    }

    /// Current time.
    pub fn t(&self) -> f64 {
        self.t
    }

    /// Current state.
    pub fn y(&self) -> &[f64; N] {
        &self.y
    }

    /// Step size proposed for the next step (0 before the first step without `h_init`).
    pub fn h(&self) -> f64 {
        self.h
    }

    /// Work counters so far.
    pub fn stats(&self) -> Stats {
        self.stats
    }

    fn scale(&self, i: usize, a: f64, b: f64) -> f64 {
        self.opts.atol[i] + self.opts.rtol * a.abs().max(b.abs())
    }

    /// `∂f/∂y` and `∂f/∂t` at the current point: `jac`'s when it has them, else forward
    /// differences.
    fn jacobian<F, J>(&mut self, f: &mut F, jac: &mut J, h: f64) -> Jacobian<N>
    where
        F: FnMut(f64, &[f64; N]) -> [f64; N],
        J: FnMut(f64, &[f64; N], f64) -> Option<Jacobian<N>>,
    {
        if let Some(exact) = jac(self.t, &self.y, h) {
            self.stats.jacobian_evals += 1;
            return exact;
        }
        let sqrt_eps = libm::sqrt(f64::EPSILON);
        let (t, y) = (self.t, self.y);
        let f0 = SVector::from(self.f0);
        let mut dy = SMatrix::<f64, N, N>::zeros();
        for j in 0..N {
            let typical = if self.opts.rtol > 0.0 {
                self.opts.atol[j] / self.opts.rtol
            } else {
                1.0
            };
            let mut yj = y;
            yj[j] = y[j] + sqrt_eps * y[j].abs().max(typical).max(f64::MIN_POSITIVE);
            let d = yj[j] - y[j];
            dy.set_column(j, &((SVector::from(f(t, &yj)) - f0) / d));
        }
        let tt = t + sqrt_eps * t.abs().max(h.abs()).max(f64::MIN_POSITIVE);
        let dt = tt - t;
        let ft = (SVector::from(f(tt, &y)) - f0) / dt;
        self.stats.rhs_evals += N as u64 + 1;
        self.stats.jacobian_evals += 1;
        Jacobian { dy, dt: ft }
    }

    /// One trial step of `hs` from the current point with the Jacobian `jac`: the new state,
    /// the embedded error estimate and the dense-output coefficients (s − 1 RHS
    /// evaluations), `None` when the stage matrix is singular or not finite.
    #[allow(clippy::type_complexity)]
    fn trial<F>(
        &self,
        f: &mut F,
        jac: &Jacobian<N>,
        hs: f64,
    ) -> Option<([f64; N], [f64; N], [[f64; N]; 3])>
    where
        F: FnMut(f64, &[f64; N]) -> [f64; N],
    {
        let tab = self.method.tableau();
        let st = tab.stages;
        let lu = stage_lu(&jac.dy, tab.gamma * hs)?;
        let t = self.t;
        let y = SVector::from(self.y);
        let mut k = [SVector::<f64, N>::zeros(); MAX_STAGES];
        for s in 0..st {
            // Stage argument and right-hand side.
            let mut rhs = if s == 0 {
                SVector::from(self.f0)
            } else {
                let mut ys = y;
                for (j, kj) in k.iter().enumerate().take(s) {
                    let a = tab.a[s][j];
                    if a != 0.0 {
                        ys.axpy(a, kj, 1.0);
                    }
                }
                SVector::from(f(t + tab.nodes[s] * hs, &ys.into()))
            };
            for (j, kj) in k.iter().enumerate().take(s) {
                rhs.axpy(tab.c[s][j] / hs, kj, 1.0);
            }
            if tab.d[s] != 0.0 {
                rhs.axpy(hs * tab.d[s], &jac.dt, 1.0);
            }
            // The factors are invertible (checked by `stage_lu`).
            lu.solve_mut(&mut rhs);
            k[s] = rhs;
        }
        // y_new = y + Σ a_sj k_j + k_s (the last stage's argument plus its k); the error
        // estimate is k_s.
        let last = st - 1;
        let mut y_new = y;
        for (j, kj) in k.iter().enumerate().take(last) {
            y_new.axpy(tab.a[last][j], kj, 1.0);
        }
        y_new += k[last];
        let mut q = [[0.0; N]; 3];
        for (r, qr) in q.iter_mut().enumerate().take(tab.dense_rows) {
            let mut v = SVector::<f64, N>::zeros();
            for (j, kj) in k.iter().enumerate().take(st) {
                v.axpy(tab.h[r][j], kj, 1.0);
            }
            *qr = v.into();
        }
        Some((y_new.into(), k[last].into(), q))
    }

    /// Takes one accepted step toward `t_end` (never past it), retrying rejected trials.
    ///
    /// Returns what the step covered; errors leave the stepper at the last accepted point.
    pub fn step<F>(&mut self, f: &mut F, t_end: f64) -> Result<StepInfo, IntegrateError>
    where
        F: FnMut(f64, &[f64; N]) -> [f64; N],
    {
        self.step_with_jacobian(f, &mut |_, _, _| None, t_end)
    }

    /// [`Rodas::step`] with `jac(t, &y, h)`, the exact Jacobian at the step's start when it
    /// returns one (counted in [`Stats::jacobian_evals`], no RHS evaluations), else forward
    /// differences.
    pub fn step_with_jacobian<F, J>(
        &mut self,
        f: &mut F,
        exact: &mut J,
        t_end: f64,
    ) -> Result<StepInfo, IntegrateError>
    where
        F: FnMut(f64, &[f64; N]) -> [f64; N],
        J: FnMut(f64, &[f64; N], f64) -> Option<Jacobian<N>>,
    {
        let dir = if t_end >= self.t { 1.0 } else { -1.0 };
        if !self.have_f0 {
            self.f0 = f(self.t, &self.y);
            self.stats.rhs_evals += 1;
            if !all_finite(&self.f0) || !all_finite(&self.y) {
                return Err(IntegrateError::NonFinite { t: self.t });
            }
            self.have_f0 = true;
        }
        if self.h <= 0.0 {
            // No explicit starting-step heuristic (it would see the stiff eigenvalues):
            // start at 1e-3 of the span and let the error test cut it.
            self.h = (1e-3 * (t_end - self.t).abs())
                .min(self.opts.h_max)
                .max(self.opts.h_min);
        }
        let mut jac_for: Option<Jacobian<N>> = None;
        let mut last_non_finite = false;
        loop {
            if self.stats.accepted + self.stats.rejected >= self.opts.max_steps {
                return Err(IntegrateError::StepBudgetExhausted { t: self.t });
            }
            let remaining = (t_end - self.t).abs();
            let mut h = self.h.min(self.opts.h_max);
            let mut last = false;
            if h >= remaining * (1.0 - 1e-12) {
                h = remaining;
                last = true;
            }
            let tiny = 16.0 * f64::EPSILON * self.t.abs().max(t_end.abs());
            if (h < self.opts.h_min && !last) || h <= tiny {
                return Err(if last_non_finite {
                    IntegrateError::NonFinite { t: self.t }
                } else {
                    IntegrateError::StepSizeUnderflow { t: self.t, h }
                });
            }
            let hs = h * dir;
            let jac = match jac_for {
                Some(j) => j,
                None => {
                    let j = self.jacobian(f, exact, hs);
                    jac_for = Some(j);
                    j
                }
            };
            let trial = self.trial(f, &jac, hs);
            self.stats.rhs_evals += self.method.stages() as u64 - 1;
            let (y_new, err_vec, q) =
                trial.unwrap_or(([f64::NAN; N], [f64::NAN; N], [[f64::NAN; N]; 3]));
            let mut err = 0.0;
            for i in 0..N {
                let sk = self.scale(i, self.y[i], y_new[i]);
                err += (err_vec[i] / sk) * (err_vec[i] / sk);
            }
            let err = libm::sqrt(err / N as f64);
            let t_new = if last { t_end } else { self.t + hs };
            let f_new = if err.is_finite() && err <= 1.0 && all_finite(&y_new) {
                self.stats.rhs_evals += 1;
                f(t_new, &y_new)
            } else {
                [f64::NAN; N]
            };
            if !err.is_finite() || !all_finite(&y_new) || (err <= 1.0 && !all_finite(&f_new)) {
                self.stats.rejected += 1;
                self.h = h * self.opts.fac_min;
                self.rejected_last = true;
                last_non_finite = true;
                continue;
            }
            last_non_finite = false;
            let expo = 1.0 / self.method.order() as f64;
            let fac = (self.opts.safety / libm::pow(err.max(1e-10), expo))
                .clamp(self.opts.fac_min, self.opts.fac_max);
            let h_new = h * fac;
            if err <= 1.0 {
                self.stats.accepted += 1;
                self.t_old = self.t;
                self.y_old = self.y;
                self.f_old = self.f0;
                self.t = t_new;
                self.y = y_new;
                self.f0 = f_new;
                self.q = q;
                let h_next = if self.rejected_last {
                    h_new.min(h)
                } else {
                    h_new
                };
                self.rejected_last = false;
                self.h = if last { h_next.max(self.h) } else { h_next };
                self.h = self.h.min(self.opts.h_max);
                return Ok(StepInfo {
                    t_old: self.t_old,
                    t_new,
                    h: hs,
                });
            }
            self.stats.rejected += 1;
            self.h = h_new.min(h);
            self.rejected_last = true;
        }
    }

    /// Dense output of the last accepted step at time `t`: cubic Hermite on the step for
    /// RODAS4 (and with [`Rodas::with_hermite_dense`]), the method's own interpolant for the
    /// others.
    pub fn dense(&self, t: f64) -> [f64; N] {
        if self.t == self.t_old {
            return self.y;
        }
        if !self.hermite {
            let th = (t - self.t_old) / (self.t - self.t_old);
            let th1 = 1.0 - th;
            let mut out = [0.0; N];
            for (i, o) in out.iter_mut().enumerate() {
                // (1−θ)y₀ + θ(y₁ + (1−θ)(q₀ + θ(q₁ + θq₂))), q₂ = 0 with two rows.
                let inner = self.q[0][i] + th * (self.q[1][i] + th * self.q[2][i]);
                *o = th1 * self.y_old[i] + th * (self.y[i] + th1 * inner);
            }
            return out;
        }
        hermite(
            self.t_old,
            &self.y_old,
            &self.f_old,
            self.t,
            &self.y,
            &self.f0,
            t,
        )
    }
}

impl<const N: usize> Stepper<N> for Rodas<N>
where
    Const<N>: DimMin<Const<N>, Output = Const<N>>,
{
    fn step<F>(&mut self, f: &mut F, t_end: f64) -> Result<StepInfo, IntegrateError>
    where
        F: FnMut(f64, &[f64; N]) -> [f64; N],
    {
        Rodas::step(self, f, t_end)
    }
    fn step_with_jacobian<F, J>(
        &mut self,
        f: &mut F,
        jac: &mut J,
        t_end: f64,
    ) -> Result<StepInfo, IntegrateError>
    where
        F: FnMut(f64, &[f64; N]) -> [f64; N],
        J: FnMut(f64, &[f64; N], f64) -> Option<Jacobian<N>>,
    {
        Rodas::step_with_jacobian(self, f, jac, t_end)
    }
    fn dense(&self, t: f64) -> [f64; N] {
        Rodas::dense(self, t)
    }
    fn t(&self) -> f64 {
        Rodas::t(self)
    }
    fn y(&self) -> &[f64; N] {
        Rodas::y(self)
    }
    fn stats(&self) -> Stats {
        Rodas::stats(self)
    }
}

/// Integrates from `(t0, y0)` to `t_end` with RODAS4 ([`Rodas::new`]), calling `on_step(t, &y)`
/// after every accepted step; returns the final state and the counters.
pub fn rodas_integrate<const N: usize, F, O>(
    f: F,
    t0: f64,
    y0: [f64; N],
    t_end: f64,
    opts: Dp45Options<N>,
    on_step: O,
) -> Result<([f64; N], Stats), (IntegrateError, Stats)>
where
    F: FnMut(f64, &[f64; N]) -> [f64; N],
    O: FnMut(f64, &[f64; N]),
    Const<N>: DimMin<Const<N>, Output = Const<N>>,
{
    super::drive(Rodas::new(opts, t0, y0), f, t_end, on_step)
}

#[cfg(test)]
mod tests {
    use super::*;

    const METHODS: [RodasMethod; 4] = [
        RodasMethod::Rodas4,
        RodasMethod::Rodas4P,
        RodasMethod::Rodas4P2,
        RodasMethod::Rodas5P,
    ];

    type M8 = SMatrix<f64, MAX_STAGES, MAX_STAGES>;
    type V8 = SVector<f64, MAX_STAGES>;

    /// The untransformed method of a tableau (Hairer & Wanner II, (7.25) backwards): Γ =
    /// (I/γ − C)⁻¹ with γ on its diagonal, α = A·Γ, the weights bᵀ = mᵀ·Γ of the solution
    /// m = A's last row + e_s and of the embedded one m − e_s; padded stages are identity
    /// rows of Γ and zero weights.
    fn untransformed(tab: &Tableau) -> (M8, M8, V8, V8) {
        let s = tab.stages;
        let ginv = M8::from_fn(|i, j| {
            if i == j {
                1.0 / tab.gamma
            } else if j < i {
                -tab.c[i][j]
            } else {
                0.0
            }
        });
        let gamma = ginv
            .try_inverse()
            .expect("Γ⁻¹ is triangular with 1/γ on its diagonal");
        let a = M8::from_fn(|i, j| if i < s { tab.a[i][j] } else { 0.0 });
        let alpha = a * gamma;
        let m = V8::from_fn(|j, _| {
            if j < s - 1 {
                tab.a[s - 1][j]
            } else if j == s - 1 {
                1.0
            } else {
                0.0
            }
        });
        let mut m_hat = m;
        m_hat[s - 1] -= 1.0;
        let b = gamma.transpose() * m;
        let b_hat = gamma.transpose() * m_hat;
        (gamma, alpha, b, b_hat)
    }

    /// The order conditions of a Rosenbrock method with weights `b` up to order `p` that
    /// are cheap to state: the tall trees (the linear problem y' = λy: bᵀ(α + Γ)^{k−1}·1 =
    /// 1/k!), the bushy trees (quadrature of y' = φ(t): Σ b_i α_i^{k−1} = 1/k, k ≠ 2), and
    /// at order 4 the two mixed trees of Hairer & Wanner II, Table 7.1; the residuals.
    fn order_residuals(tab: &Tableau, gamma: &M8, alpha: &M8, b: &V8, p: u32) -> Vec<f64> {
        let g = tab.gamma;
        let one = V8::from_fn(|i, _| if i < tab.stages { 1.0 } else { 0.0 });
        let beta = alpha + gamma;
        let mut r = Vec::new();
        let mut v = one;
        let mut fact = 1.0;
        for k in 1..=p {
            fact *= k as f64;
            r.push(b.dot(&v) - 1.0 / fact);
            v = beta * v;
        }
        let nodes = alpha * one;
        for k in 3..=p {
            let w = nodes.map(|x| x.powi(k as i32 - 1));
            r.push(b.dot(&w) - 1.0 / k as f64);
        }
        if p >= 4 {
            // β' = strictly lower β·1.
            let strict = beta - M8::from_diagonal_element(g) * M8::from_diagonal(&one);
            let bp = strict * one;
            let t4b = b.component_mul(&nodes).dot(&(alpha * bp));
            r.push(t4b - (1.0 / 8.0 - g / 3.0));
            let t4c = b.dot(&(strict * nodes.component_mul(&nodes)));
            r.push(t4c - (1.0 / 12.0 - g / 3.0));
        }
        r
    }

    #[test]
    fn every_tableau_is_consistent_and_has_its_order_and_embedded_order() {
        for m in METHODS {
            let tab = m.tableau();
            let s = tab.stages;
            let (gamma, alpha, b, b_hat) = untransformed(tab);
            // The check sees a digit off in the 7th place.
            let mut bad = *tab;
            bad.c[s - 1][2] *= 1.0 + 1e-6;
            let (g2, a2, b2, _) = untransformed(&bad);
            let r = order_residuals(&bad, &g2, &a2, &b2, m.order());
            assert!(r.iter().any(|x| x.abs() > 1e-9), "{m:?} perturbed: {r:?}");
            // The nodes are α's row sums and d the row sums of Γ.
            for i in 0..s {
                let ai: f64 = (0..s).map(|j| alpha[(i, j)]).sum();
                let gi: f64 = (0..s).map(|j| gamma[(i, j)]).sum();
                assert!(
                    (ai - tab.nodes[i]).abs() < 1e-12,
                    "{m:?}: α_{i} {ai} vs {}",
                    tab.nodes[i]
                );
                assert!(
                    (gi - tab.d[i]).abs() < 1e-12,
                    "{m:?}: γ_{i} {gi} vs {}",
                    tab.d[i]
                );
            }
            // The solution has the method's order, the embedded one one lower but not the full.
            let r = order_residuals(tab, &gamma, &alpha, &b, m.order());
            assert!(r.iter().all(|x| x.abs() < 1e-12), "{m:?}: {r:?}");
            let r = order_residuals(tab, &gamma, &alpha, &b_hat, m.order() - 1);
            assert!(r.iter().all(|x| x.abs() < 1e-12), "{m:?} embedded: {r:?}");
            let r = order_residuals(tab, &gamma, &alpha, &b_hat, m.order());
            assert!(
                r.iter().any(|x| x.abs() > 1e-6),
                "{m:?} embedded has full order: {r:?}"
            );
            // L-stable: R(∞) = 1 − bᵀ(α + Γ)⁻¹·1 = 0 (stiffly accurate).
            let one = V8::from_fn(|i, _| if i < s { 1.0 } else { 0.0 });
            let beta = alpha + gamma;
            let r_inf = 1.0 - b.dot(&(beta.try_inverse().unwrap() * one));
            assert!(r_inf.abs() < 1e-12, "{m:?}: R(∞) = {r_inf}");
            // The padded entries are zero.
            for i in s..MAX_STAGES {
                assert!(tab.a[i].iter().chain(&tab.c[i]).all(|x| *x == 0.0));
            }
        }
    }

    /// Fixed steps of `h` (h_min = h_max, tolerances that accept every step) from `(0, y0)`
    /// to `t_end` with the exact Jacobian `jac`; the largest error against `exact` at the
    /// step points and at the midpoints of the steps (dense output).
    fn fixed_steps<const N: usize>(
        m: RodasMethod,
        f: impl Fn(f64, &[f64; N]) -> [f64; N],
        jac: impl Fn(f64, &[f64; N]) -> Jacobian<N>,
        exact: impl Fn(f64) -> [f64; N],
        t_end: f64,
        h: f64,
    ) -> (f64, f64)
    where
        Const<N>: DimMin<Const<N>, Output = Const<N>>,
    {
        let opts = Dp45Options::<N> {
            h_init: Some(h),
            h_min: h * (1.0 - 1e-9),
            h_max: h,
            ..Dp45Options::uniform(1e6, 1e6)
        };
        let mut s = Rodas::with_method(m, opts, 0.0, exact(0.0));
        let mut ff = |t: f64, y: &[f64; N]| f(t, y);
        let mut jj = |t: f64, y: &[f64; N], _h: f64| Some(jac(t, y));
        let (mut at_steps, mut at_mid): (f64, f64) = (0.0, 0.0);
        while s.t() < t_end {
            let info = s.step_with_jacobian(&mut ff, &mut jj, t_end).unwrap();
            let (want, mid) = (exact(info.t_new), 0.5 * (info.t_old + info.t_new));
            let (want_mid, got_mid) = (exact(mid), s.dense(mid));
            for i in 0..N {
                at_steps = at_steps.max((s.y()[i] - want[i]).abs());
                at_mid = at_mid.max((got_mid[i] - want_mid[i]).abs());
            }
        }
        (at_steps, at_mid)
    }

    /// y₁' = −2t·y₁², y₂' = cos t·y₂ + y₁ − 1/(1 + t²): y = [1/(1 + t²), e^(sin t)], a
    /// nonlinear, non-autonomous, non-stiff system.
    fn nonlinear(m: RodasMethod, h: f64) -> (f64, f64) {
        fixed_steps(
            m,
            |t, y: &[f64; 2]| {
                [
                    -2.0 * t * y[0] * y[0],
                    libm::cos(t) * y[1] + y[0] - 1.0 / (1.0 + t * t),
                ]
            },
            |t, y| Jacobian {
                dy: SMatrix::<f64, 2, 2>::new(-4.0 * t * y[0], 0.0, 1.0, libm::cos(t)),
                dt: SVector::<f64, 2>::new(
                    -2.0 * y[0] * y[0],
                    -libm::sin(t) * y[1] + 2.0 * t / ((1.0 + t * t) * (1.0 + t * t)),
                ),
            },
            |t| [1.0 / (1.0 + t * t), libm::exp(libm::sin(t))],
            2.0,
            h,
        )
    }

    #[test]
    fn every_method_converges_with_its_order_on_a_nonlinear_non_autonomous_problem() {
        for m in METHODS {
            let e: Vec<(f64, f64)> = [0.1, 0.05, 0.025]
                .iter()
                .map(|h| nonlinear(m, *h))
                .collect();
            let p = m.order() as f64;
            // Dense output: cubic Hermite for RODAS4, its own of order 3 (Rodas4P, Rodas4P2)
            // and 4 (Rodas5P): local error of order one more, as the step's at the midpoint.
            let dense = if m == RodasMethod::Rodas5P { 5.0 } else { 4.0 };
            for w in e.windows(2) {
                let order = libm::log2(w[0].0 / w[1].0);
                assert!(
                    order > p - 0.3 && order < p + 0.6,
                    "{m:?}: order {order}, {e:?}"
                );
                let order = libm::log2(w[0].1 / w[1].1);
                let ok = order > dense - 0.3 && order < dense + 0.6;
                assert!(ok, "{m:?}: dense order {order}, {e:?}");
            }
        }
    }

    /// Prothero–Robinson: y' = λ(y − sin t) + cos t, y(0) = 0, solution sin t for every λ;
    /// with λ = −10⁶ and steps h ≫ 1/|λ| a Rosenbrock method's error is set by how its
    /// stages treat the stiff forced term, where RODAS4 loses order.
    fn prothero_robinson(m: RodasMethod, h: f64) -> (f64, f64) {
        let lam = -1e6;
        fixed_steps(
            m,
            move |t, y: &[f64; 1]| [lam * (y[0] - libm::sin(t)) + libm::cos(t)],
            move |t, _| Jacobian {
                dy: SMatrix::<f64, 1, 1>::new(lam),
                dt: SVector::<f64, 1>::new(-lam * libm::cos(t) - libm::sin(t)),
            },
            |t| [libm::sin(t)],
            2.0,
            h,
        )
    }

    #[test]
    fn the_steinebach_methods_avoid_rodas4s_order_reduction_on_prothero_robinson() {
        let hs = [0.1, 0.05, 0.025];
        let e: Vec<Vec<(f64, f64)>> = METHODS
            .iter()
            .map(|m| hs.iter().map(|h| prothero_robinson(*m, *h)).collect())
            .collect();
        let order = |v: &[(f64, f64)]| libm::log2(v[0].0 / v[2].0) / 2.0;
        // RODAS4 drops to order ~1 at the step points (2e-9 at h = 0.1).
        let rodas4 = &e[0];
        assert!(order(rodas4) < 1.5, "RODAS4: {rodas4:?}");
        for (m, v) in METHODS.iter().zip(&e).skip(1) {
            // Order ~3 here, and at every step ≥ 100× below RODAS4 at the step points and
            // ≥ 10× at the midpoints (their dense output against RODAS4's Hermite).
            assert!(order(v) > 2.7, "{m:?}: {v:?}");
            for (a, b) in v.iter().zip(rodas4) {
                assert!(
                    a.0 < 1e-2 * b.0 && a.1 < 0.1 * b.1,
                    "{m:?}: {v:?} vs {rodas4:?}"
                );
            }
        }
    }

    /// y' = A y with A = [[−1, 1], [0, −10⁶]]: y₂ = e^(−10⁶ t), y₁ = e^(−t) + (e^(−t) −
    /// e^(−10⁶ t))/(10⁶ − 1) from y(0) = [1, 1]; stiff (ratio 10⁶): every method with the
    /// exact Jacobian, adaptive, within 10·rtol, its step not bounded by stability (an
    /// explicit method needs ~10⁶ steps) and no evaluation spent on the Jacobian.
    #[test]
    fn every_method_solves_a_stiff_linear_system_with_an_exact_jacobian() {
        let lam = 1e6;
        let f = |_t: f64, y: &[f64; 2]| [-y[0] + y[1], -lam * y[1]];
        let jac = Jacobian {
            dy: SMatrix::<f64, 2, 2>::new(-1.0, 1.0, 0.0, -lam),
            dt: SVector::<f64, 2>::zeros(),
        };
        let exact = |t: f64| {
            let (e1, e2) = (libm::exp(-t), libm::exp(-lam * t));
            [e1 + (e1 - e2) / (lam - 1.0), e2]
        };
        for m in METHODS {
            for rtol in [1e-6, 1e-9] {
                let opts = Dp45Options::<2>::uniform(rtol, rtol * 1e-3);
                let mut s = Rodas::with_method(m, opts, 0.0, [1.0, 1.0]);
                let mut worst: f64 = 0.0;
                let mut ff = f;
                while s.t() < 2.0 {
                    s.step_with_jacobian(&mut ff, &mut |_, _, _| Some(jac), 2.0)
                        .unwrap();
                    let want = exact(s.t());
                    worst = worst.max((s.y()[0] - want[0]).abs());
                    worst = worst.max((s.y()[1] - want[1]).abs());
                }
                let st = s.stats();
                assert!(
                    worst < 10.0 * rtol,
                    "{m:?} rtol {rtol}: worst {worst}, {st:?}"
                );
                // 1 + s per accepted step (its stages and f at its end), s − 1 per rejected.
                let n = m.stages() as u64;
                assert_eq!(st.jacobian_evals, st.accepted, "{st:?}");
                assert_eq!(st.rhs_evals, 1 + n * st.accepted + (n - 1) * st.rejected);
                assert!(st.accepted < 2000, "{m:?} rtol {rtol}: {st:?}");
            }
        }
    }

    /// Adaptive on the oscillator y'' = −y: the dense output, sampled at five points of
    /// every step, within 1e-7 of cos t at rtol 1e-10.
    #[test]
    fn every_method_has_an_accurate_dense_output() {
        let mut f = |_t: f64, y: &[f64; 2]| [y[1], -y[0]];
        for m in METHODS {
            let mut stats = Vec::new();
            for hermite in [false, true] {
                let opts = Dp45Options::<2>::uniform(1e-10, 1e-12);
                let mut s =
                    Rodas::with_method(m, opts, 0.0, [1.0, 0.0]).with_hermite_dense(hermite);
                assert_eq!(s.hermite_dense(), hermite || m == RodasMethod::Rodas4);
                let mut worst: f64 = 0.0;
                while s.t() < 6.0 {
                    let info = s.step(&mut f, 6.0).unwrap();
                    for k in 0..=4 {
                        let t = info.t_old + (info.t_new - info.t_old) * k as f64 / 4.0;
                        worst = worst.max((s.dense(t)[0] - libm::cos(t)).abs());
                    }
                }
                assert!(worst < 1e-7, "{m:?} hermite {hermite}: {worst}");
                assert_eq!(s.method(), m);
                stats.push(s.stats());
            }
            // The dense output does not change the steps.
            assert_eq!(stats[0], stats[1], "{m:?}");
        }
    }
}

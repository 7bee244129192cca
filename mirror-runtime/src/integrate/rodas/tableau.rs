//! The tableaus of [`RodasMethod`](super::RodasMethod): RODAS4 from rodas.f's digits and
//! Steinebach's Rodas4P, Rodas4P2 and Rodas5P, all in rodas.f's transformed form.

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
pub(super) const MAX_STAGES: usize = 8;

/// A stiffly accurate Rosenbrock method in rodas.f's transformed form (Hairer & Wanner II,
/// §IV.7, (7.25)), as OrdinaryDiffEq.jl stores it: stage i solves
/// `(I/(γh) − J) k_i = f(t + α_i h, y + Σ_{j<i} a_ij k_j) + Σ_{j<i} (C_ij/h) k_j + h d_i ∂f/∂t`,
/// the solution is the last stage's argument plus its k (`y + Σ a_sj k_j + k_s`) and the
/// embedded estimate's difference is `k_s`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(in crate::integrate) struct Tableau {
    /// Number of stages s (≤ [`MAX_STAGES`]).
    pub(in crate::integrate) stages: usize,
    /// Order of the solution (the embedded one is one lower).
    pub(in crate::integrate) order: u32,
    /// The diagonal γ.
    pub(in crate::integrate) gamma: f64,
    /// `a_ij` (row i: stage i's argument), zero on and above the diagonal.
    pub(in crate::integrate) a: [[f64; MAX_STAGES]; MAX_STAGES],
    /// `C_ij`, zero on and above the diagonal.
    pub(in crate::integrate) c: [[f64; MAX_STAGES]; MAX_STAGES],
    /// The nodes α_i.
    pub(in crate::integrate) nodes: [f64; MAX_STAGES],
    /// `d_i = γ_i`, the row sums of the untransformed Γ.
    pub(in crate::integrate) d: [f64; MAX_STAGES],
    /// Dense output: `q_r = Σ_i h_ri k_i` and
    /// `y(t₀ + θh) = (1−θ)y₀ + θ(y₁ + (1−θ)(q₀ + θ(q₁ + θq₂)))`.
    pub(in crate::integrate) h: [[f64; MAX_STAGES]; 3],
    /// Rows of `h` in use; 0: the cubic Hermite interpolant instead.
    pub(in crate::integrate) dense_rows: usize,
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

pub(super) const RODAS4_TABLEAU: Tableau = rodas4();
pub(super) const RODAS4P_TABLEAU: Tableau = Tableau {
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
pub(super) const RODAS4P2_TABLEAU: Tableau = Tableau {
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
pub(super) const RODAS5P_TABLEAU: Tableau = Tableau {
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

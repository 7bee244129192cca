// Two mistakes in different stages (an expression, a key of a section): both are reported.
mirror_derive::device! {
    name = bad,
    gamma = d / (L * sin(theta)) * lnn(d / (d - L * sin(theta))),
    geometry { W = 500e-6, L = 230e-6, d = 12e-6, eps = 8.85e-12 },
    c0 = eps * W * L / d,
    mechanics { k = 3.9e-6, omega_n = 26500.0, zetaa = 0.2 },
    electrical { r = 100.0, cp = 3.0e-7 },
    controller { kappa = [0.0035, 1.0, 25.0], k = [1.0, 1.0, 1.0], sigma = [0.5, 0.5] },
    operation { v_bias = 200.0, theta_min_deg = -0.2, theta_max_deg = 2.7 },
}

fn main() {}

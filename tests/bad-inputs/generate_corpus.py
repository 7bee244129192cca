# Generates the bad-input corpus from geometries/rectangular.toml; run from the repository root.
# Each case is the paper's device with one defect. Expected errors are in EXPECTED.
import math, re, os
base = open('geometries/rectangular.toml').read()
# strip comments for compact cases
lines = [l for l in base.splitlines() if not l.strip().startswith('#')]
base = "\n".join(l.split('  #')[0].rstrip() if '#' in l and not l.strip().startswith('gamma') else l for l in lines) + "\n"
def sub(old, new, count=1):
    assert old in base, old
    return base.replace(old, new, count)
G = 'gamma = "d / (L * sin(theta)) * ln((d - 0.5 * l * tan(theta)) / (d - L * sin(theta)))"'
assert G in base
cases = {
 "syntax_unclosed_table_header": base.replace("[mechanics]", "[mechanics"),
 "syntax_double_equals": sub("k = 3.9e-6", "k = = 3.9e-6"),
 "syntax_unterminated_string": sub(G, 'gamma = "d / (L * sin(theta))'),
 "unknown_key": sub("zeta = 0.2", "zeta = 0.2\nzetta = 0.3"),
 "unknown_table": base + "\n[extras]\nx = 1.0\n",
 "duplicate_key": sub("k = 3.9e-6", "k = 3.9e-6\nk = 4.0e-6"),
 "missing_key": sub("k = 3.9e-6\n", ""),
 "missing_table": re.sub(r"\[electrical\]\n(?:[a-z]+ = [^\n]*\n)+", "", base),
 "wrong_type_quoted_number": sub("k = 3.9e-6", 'k = "3.9e-6"'),
 "wrong_type_scalar_for_array": sub("kappa = [0.0035, 1.0, 25.0]", "kappa = 0.0035"),
 "wrong_array_length": sub("kappa = [0.0035, 1.0, 25.0]", "kappa = [0.0035, 1.0]"),
 "zero_stiffness": sub("k = 3.9e-6", "k = 0.0"),
 "negative_resistance": sub("r = 100.0", "r = -100.0"),
 "nan_natural_frequency": sub("omega_n = 26500.0", "omega_n = nan"),
 "infinite_capacitance": sub("cp = 3.0e-7", "cp = inf"),
 "absurd_bias": sub("v_bias = 200.0", "v_bias = 1e40"),
 "sigma_out_of_range": sub("sigma = [0.5, 0.5]", "sigma = [1.5, 0.5]"),
 "negative_kappa": sub("kappa = [0.0035, 1.0, 25.0]", "kappa = [-0.0035, 1.0, 25.0]"),
 "both_omega_n_and_j": sub("omega_n = 26500.0", "omega_n = 26500.0\nj = 5.5e-15"),
 "neither_zeta_nor_b": sub("zeta = 0.2\n", ""),
 "theta_min_above_theta_max": sub("theta_min_deg = -0.2", "theta_min_deg = 2.8"),
 "theta_max_beyond_touch": sub("theta_max_deg = 2.7", "theta_max_deg = 3.5"),
 "theta_in_radians_looks_like_degrees": sub("theta_max_deg = 2.7", "theta_max = 2.7"),
 "theta_range_excludes_flat": sub("theta_min_deg = -0.2", "theta_min_deg = 0.5"),
 "gamma_caret_power": sub(G, 'gamma = "1.0 + theta ^ 2"'),
 "gamma_unknown_function": sub(G, 'gamma = "d / (L * sinh2(theta))"'),
 "gamma_unknown_name": sub(G, 'gamma = "d / (Lx * sin(theta)) * ln(d / (d - L * sin(theta)))"'),
 "gamma_number_glued_to_name": sub(G, 'gamma = "1.0 + 2theta"'),
 "gamma_empty": sub(G, 'gamma = ""'),
 "gamma_constant": sub(G, 'gamma = "d / L"'),
 "gamma_derivative_changes_sign": sub(G, 'gamma = "1.0 + powi(theta - 0.01, 2)"'),
 "gamma_undefined_in_range": sub(G, 'gamma = "1.0 + ln(theta - 0.01)"'),
 "gamma_pole_in_range": sub(G, 'gamma = "1.0 + 1.0 / theta"'),
 # Two removable 0/0 points 1e-4 rad apart inside one term: no series branch is accurate.
 "gamma_removable_points_too_close": sub(G, 'gamma = "1.0 + sin(theta) * sin(theta - 1e-4) / (theta * (theta - 1e-4))"'),
 "gamma_closure": sub(G, 'gamma = "|x| x + theta"'),
 "gamma_string_literal": sub(G, "gamma = 'sin(\"theta\")'"),
 "c0_negative": sub('c0 = "eps * W * L / d"', 'c0 = "-eps * W * L / d"'),
 "c0_depends_on_theta": sub('c0 = "eps * W * L / d"', 'c0 = "eps * W * L / d * theta"'),
 "gains_violate_conditions": sub("sigma = [0.5, 0.5]", "c = [1.0e5, 2.0e5, 6.0e5]"),
 "static_bias_too_low": sub("v_bias = 200.0", "v_bias = 50.0"),
 "deep_nesting_1000": sub(G, 'gamma = "' + "(" * 1000 + "theta" + ")" * 1000 + '"'),
 "huge_expression_10k_nodes": sub(G, 'gamma = "' + " + ".join(f"{i}.0 * sin(theta)" for i in range(1, 5001)) + ' + nope"'),
 "inject_rust_in_device_name": sub('name = "rectangular"', 'name = "x; pub fn evil() {}"'),
 "inject_rust_in_parameter_name": sub("[geometry]\n", '[geometry]\n"a}; fn evil() {" = 1.0\n'),
 "inject_rust_in_gamma": sub(G, 'gamma = "theta } fn evil() { 1.0"'),
 "unicode_identifier": sub(G, 'gamma = "1.0 + θ"'),
 "unicode_key": base.replace("[geometry]\n", "[geometry]\nγ = 1.0\n"),
 "helper_cycle": sub("[capacitance]", '[helpers]\na = "b + theta"\nb = "a * 2.0"\n\n[capacitance]'),
 "empty_file": "",
 # In range for the schema, absurd for the law's arithmetic or a unit slip (plausibility).
 "sigma_near_zero_overflows_law": sub("sigma = [0.5, 0.5]", "sigma = [1e-25, 0.5]"),
 "omega_n_absurd_overflows_law": sub("omega_n = 26500.0", "omega_n = 1e29"),
 "bias_near_i64_max": sub("v_bias = 200.0", "v_bias = 9.2e18"),
 "gap_in_metres_not_microns": sub("d = 12e-6", "d = 12"),
 # Unit slips found by the physics groups (issue 25): the key and the unit are named.
 "all_lengths_in_micrometres": base.replace("W = 500e-6", "W = 500").replace("L = 230e-6", "L = 230").replace("l = 40e-6", "l = 40").replace("d = 12e-6", "d = 12"),
 "length_in_micrometres_breaks_gamma": sub("L = 230e-6", "L = 230"),
 "stiffness_in_millinewton_metres": sub("k = 3.9e-6", "k = 3.9e-3"),
 "output_capacitance_in_nanofarads": sub("cp = 3.0e-7", "cp = 300.0"),
 "permittivity_in_picofarads_per_metre": sub("eps = 8.85e-12", "eps = 8.85"),
 "theta_min_degrees_in_rad_key": sub("theta_min_deg = -0.2", "theta_min = -0.05"),
 "kappa1_degrees_as_rad": sub("kappa = [0.0035, 1.0, 25.0]", "kappa = [0.2, 1.0, 25.0]"),
 # Bounded work (issue 13, class 4): each must stop at a documented limit, quickly.
 "gamma_300_factors": sub(G, 'gamma = "' + " * ".join(f"(1.0 + {i}.0e-4 * sin(theta + {i}.0e-3))" for i in range(1, 301)) + '"'),
 "gamma_190_nested_sin": sub(G, 'gamma = "1.0 + ' + "sin(" * 190 + "theta" + ")" * 190 + '"'),
 "gamma_sum_10k_terms": sub(G, 'gamma = "1.0 + ' + " + ".join(f"{i}.0e-6 * sin({i}.0 * theta)" for i in range(1, 10001)) + '"'),
 "helpers_nested_1000_deep": sub("[capacitance]", "[helpers]\n" + "\n".join(f'g{i} = "ln(1.0 + g{i-1})"' for i in range(1, 1000)) + '\ng0 = "theta"\n\n[capacitance]').replace(G, 'gamma = "1.0 + g999"'),
 "helpers_1000_in_reverse_order": sub("[capacitance]", "[helpers]\n" + "\n".join(f'h{i} = "h{i+1} + 1.0e-9 * theta"' for i in range(999)) + '\nh999 = "theta"\n\n[capacitance]').replace(G, 'gamma = "1.0 + h0"'),
 "helpers_3000_in_reverse_order": sub("[capacitance]", "[helpers]\n" + "\n".join(f'h{i} = "h{i+1} + 1.0e-9 * theta"' for i in range(3000)) + '\nh3000 = "theta"\n\n[capacitance]').replace(G, 'gamma = "1.0 + h0"'),
 # Right culprit and words (issue 13, class 6).
 "gamma_sqrt_of_negative": sub(G, 'gamma = "sin(theta) / theta * sqrt(theta - 1.0)"'),
 "gamma_powf_of_negative": sub(G, 'gamma = "sin(theta) / theta + powf(theta - 1.0, 1.5)"'),
 "gamma_exp_overflow": sub(G, 'gamma = "sin(theta) / theta * exp(800.0 + theta)"'),
 "gamma_negative_in_range": sub(G, 'gamma = "1.0 - 30.0 * theta"'),
 "cr_only": "\r",
 # The adaptive law's keys ([uncertainty], [controller] adaptation).
 "uncertainty_relative_not_below_one": sub("sigma = [0.5, 0.5]", 'sigma = [0.5, 0.5]\nlaw = "adaptive_barrier"') + "\n[uncertainty]\nk = 1.5\n",
 "uncertainty_interval_reversed": sub("sigma = [0.5, 0.5]", 'sigma = [0.5, 0.5]\nlaw = "adaptive_barrier"') + "\n[uncertainty]\nc0 = [9e-14, 8e-14]\n",
 "uncertainty_box_excludes_nominal": sub("sigma = [0.5, 0.5]", 'sigma = [0.5, 0.5]\nlaw = "adaptive_barrier"') + "\n[uncertainty]\nk = [1e-6, 2e-6]\n",
 "uncertainty_unknown_parameter": sub("sigma = [0.5, 0.5]", 'sigma = [0.5, 0.5]\nlaw = "adaptive_barrier"') + "\n[uncertainty]\nstiffness = 0.1\n",
 "adaptation_not_positive": sub("sigma = [0.5, 0.5]", 'sigma = [0.5, 0.5]\nlaw = "adaptive_barrier"\nadaptation = [1e7, -1.0, 1e7]'),
 "adaptation_without_adaptive_law": sub("sigma = [0.5, 0.5]", "sigma = [0.5, 0.5]\nadaptation = [1e7, 1e7, 1e7]"),
 "measurement_unknown_state": base + '\n[measurement]\nstates = ["theta", "omgea", "vap"]\n',
 "measurement_omega_without_observer": base + '\n[measurement]\nstates = ["theta", "vap"]\n',
 "observer_unknown_kind": base + '\n[measurement]\nstates = ["theta", "vap"]\n\n[observer]\nkind = "extended"\n',
 # The real culprit first (issue 26, class 1): one key's own value, before any derived check
 # (the law's arithmetic, the gain conditions) blames another key.
 "bias_zero": sub("v_bias = 200.0", "v_bias = 0.0"),
 "stiffness_absurdly_small": sub("k = 3.9e-6", "k = 1e-30"),
 "damping_ratio_absurd": sub("zeta = 0.2", "zeta = 1e20"),
 "theta_max_one_ulp_below_touch": sub("theta_max_deg = 2.7", "theta_max = " + repr(math.nextafter(math.asin(12e-6 / 230e-6), 0.0))),
 "sample_rate_absurd": sub("sigma = [0.5, 0.5]", "sigma = [0.5, 0.5]\nsample_rate_hz = 1e30"),
 "uncertainty_box_absurd": sub("sigma = [0.5, 0.5]", 'sigma = [0.5, 0.5]\nlaw = "adaptive_barrier"') + "\n[uncertainty]\nc0 = [1e-30, 1e30]\n",
 # Non-finite or absurd noise (class 2): refused at the key, not printed as null later.
 "measurement_noise_absurd": base + '\n[measurement]\nstates = ["theta", "omega", "vap"]\nnoise_theta = 1.0\n',
 "observer_bandwidth_absurd": base + '\n[measurement]\nstates = ["theta", "vap"]\n\n[observer]\nkind = "extended_state"\nbandwidth_hz = 1e300\n',
 "observer_bandwidth_beyond_any_loop": base + '\n[measurement]\nstates = ["theta", "vap"]\n\n[observer]\nkind = "extended_state"\nbandwidth_hz = 1e20\n',
}
# Drive layouts ([[electrode]]): the paper's device written out as electrodes, with one defect.
CAP = '[capacitance]\n' + G + '\nc0 = "eps * W * L / d"\nnormalize = false\n'
assert CAP in base
AMP = '[[electrode]]\nname = "positive"\ndrive = "amplifier"\n' + G + '\nc0 = "eps * W * L / d"\n'
FIX = '[[electrode]]\nname = "negative"\ndrive = "fixed"\nvoltage = 200.0\nmirror_of = "positive"\n'
layout = base.replace(CAP, AMP + "\n" + FIX).replace("v_bias = 200.0\n", "")
def lsub(old, new):
    assert old in layout, old
    return layout.replace(old, new, 1)
cases.update({
 "electrode_two_amplifiers": lsub('name = "negative"\ndrive = "fixed"\nvoltage = 200.0\nmirror_of = "positive"', 'name = "negative"\ndrive = "amplifier"\nmirror_of = "positive"'),
 "electrode_mirror_of_unknown": lsub('mirror_of = "positive"', 'mirror_of = "positve"'),
 "electrode_fixed_without_voltage": lsub("voltage = 200.0\n", ""),
 "electrode_and_capacitance": layout.replace("[[electrode]]\nname = \"positive\"", CAP + "\n[[electrode]]\nname = \"positive\"", 1),
 "electrode_unknown_drive": lsub('drive = "fixed"', 'drive = "fix"'),
 "electrode_unknown_key": lsub("voltage = 200.0", "voltag = 200.0"),
 "electrode_v_bias_with_layout": lsub("[operation]\n", "[operation]\nv_bias = 200.0\n"),
 "electrode_fixed_own_gamma": lsub('mirror_of = "positive"', 'gamma = "1.0 + theta"'),
 "electrode_no_amplifier": lsub('drive = "amplifier"', 'drive = "fixed"\nvoltage = 100.0'),
 "electrode_fixed_voltage_zero": lsub("voltage = 200.0", "voltage = 0.0"),
 "electrode_fixed_without_mirror_of": lsub('mirror_of = "positive"\n', ""),
 # An identifier by the pattern, but a Rust keyword (issue 26, class 5).
 "electrode_named_rust_keyword": lsub('name = "negative"', 'name = "type"'),
 # One-sided (no fixed electrode) with the paper's range: θ = 0 needs V_ap = 0, g3 = 0.
 "one_sided_range_includes_flat": layout.replace("\n" + FIX, ""),
})
for name, text in cases.items():
    open(f"tests/bad-inputs/{name}.toml", "w").write(text)
# A Latin-1 byte in a comment: an invalid UTF-8 byte, located at its line and column.
open("tests/bad-inputs/bad_utf8_in_comment.toml", "wb").write(base.encode().replace(b"[mechanics]\n", b"[mechanics]  # caf\xe9 au lait\n", 1))
# One byte over the 1 MiB file limit (a comment), refused before it is read.
open("tests/bad-inputs/file_over_1_mib.toml", "w").write(base + "#" * (2**20 - len(base.encode()) - 1) + "\n" + "#")
open("tests/bad-inputs/binary_file.toml", "wb").write(bytes([0x00, 0xff, 0xfe, 0x7f, 0x80, 0x89, 0x50, 0x4e, 0x47, 0x0d, 0x0a, 0x1a]) * 8)
print(len(cases) + 3)

//! How much of the symbolic budget a real design uses: every built-in device's whole
//! derivation (γ…γ‴, plant, controller with α̇1, α̇2 and u, Lyapunov function, static curve,
//! series variants, checks) interns about 600–700 graph nodes and 1 600 operands, two orders
//! of magnitude below the budget that stops a runaway derivation.

use mirror_codegen::{builtin_devices, derive, parse_spec};

#[test]
fn built_in_designs_use_a_small_part_of_the_graph_budget() {
    for (name, src) in builtin_devices() {
        let d = derive(&parse_spec(src).expect("spec")).expect("design");
        let g = &d.graph;
        assert!(!g.exhausted(), "{name}");
        assert!(
            g.len() <= 1_000 && g.operand_total() <= 2_500,
            "{name}: {} nodes, {} operands (measured ≈ 700 and 1 600)",
            g.len(),
            g.operand_total()
        );
        assert!(g.len() * 200 < g.node_budget() && g.operand_total() * 500 < g.operand_budget());
    }
}

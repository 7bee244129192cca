//! The `mirror` command-line tool: design checks, γ evaluation, closed-loop simulations and
//! the paper's figures for electrostatic torsional micro-mirrors.
mod cli;

fn main() {
    std::process::exit(cli::run());
}

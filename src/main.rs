//! The `mirror` command-line tool: design checks, γ evaluation, closed-loop simulations and
//! the paper's figures for electrostatic torsional micro-mirrors.
mod cli;

fn main() {
    // A closed stdout (e.g. `mirror check | head`) ends the process quietly, like other
    // command-line tools, instead of printing a panic.
    let default_hook = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        let msg = info
            .payload()
            .downcast_ref::<String>()
            .map(String::as_str)
            .or_else(|| info.payload().downcast_ref::<&str>().copied())
            .unwrap_or("");
        if msg.contains("failed printing to stdout") {
            std::process::exit(141);
        }
        default_hook(info);
    }));
    std::process::exit(cli::run());
}

//! The `mirror` command-line tool: design checks, γ evaluation, closed-loop simulations and
//! the paper's figures for electrostatic torsional micro-mirrors.
#![warn(clippy::too_many_lines)]
mod cli;

fn main() {
    // Every write to stdout goes through `cli::stdout_fmt`, which ends the process on a
    // failed write: quietly for a closed pipe (`mirror check | head`), with an error and exit
    // code 2 otherwise. This hook does the same for a `println!` that is not routed there.
    let default_hook = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        let msg = info
            .payload()
            .downcast_ref::<String>()
            .map(String::as_str)
            .or_else(|| info.payload().downcast_ref::<&str>().copied())
            .unwrap_or("");
        if let Some(why) = msg.strip_prefix("failed printing to stdout: ") {
            if why.starts_with("Broken pipe") {
                std::process::exit(141);
            }
            eprintln!("error: cannot write to stdout: {why}");
            std::process::exit(2);
        }
        // stderr closed early (`mirror check bad.toml 2>&1 | head -1`): nothing can be
        // reported any more; end as for a closed stdout, or as a failed write.
        if let Some(why) = msg.strip_prefix("failed printing to stderr: ") {
            std::process::exit(if why.starts_with("Broken pipe") {
                141
            } else {
                2
            });
        }
        default_hook(info);
    }));
    // Past the file-size limit (`ulimit -f`) a write fails with EFBIG and is reported like
    // any failed write (exit 2, the temporary file removed), instead of SIGXFSZ ending
    // the process.
    #[cfg(unix)]
    // SAFETY: setting a signal's disposition to SIG_IGN, before any thread starts.
    unsafe {
        libc::signal(libc::SIGXFSZ, libc::SIG_IGN);
    }
    let code = cli::run();
    // What is still buffered (a last line without a newline) must reach stdout too.
    if let Err(e) = std::io::Write::flush(&mut std::io::stdout()) {
        cli::stdout_failed(&e);
    }
    std::process::exit(code);
}

//! Runs the `mirror` binary under a wall-clock and an address-space limit, so that a hang, a
//! runaway allocation or an abort fails a test instead of stalling or crashing it.
#![allow(dead_code)]

use std::io::Read as _;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// Per-run wall-clock limit: a hang guard. The slowest hostile input takes a few seconds in
/// a debug build; the limit is generous for a loaded machine.
pub const TIME_LIMIT: Duration = Duration::from_secs(60);

/// Per-run address-space limit (`ulimit -v`), KiB: 512 MiB. The slowest hostile inputs need
/// about 50 MB.
pub const MEMORY_LIMIT_KIB: u64 = 512 * 1024;

/// How a limited run ended.
pub struct Run {
    /// The exit code; `None` when a signal ended the run (an abort, the kill at the limit).
    pub code: Option<i32>,
    /// Its standard output.
    pub stdout: String,
    /// Its standard error.
    pub stderr: String,
    /// Whether it was killed at [`TIME_LIMIT`].
    pub timed_out: bool,
}

/// Runs `mirror` with `args` (in the manifest directory) under [`TIME_LIMIT`] and
/// [`MEMORY_LIMIT_KIB`], through `sh -c 'ulimit -v …; exec …'`.
pub fn run_limited(args: &[String]) -> Run {
    let mut child = Command::new("sh")
        .arg("-c")
        .arg(format!(
            "ulimit -v {MEMORY_LIMIT_KIB} && exec \"$0\" \"$@\""
        ))
        .arg(env!("CARGO_BIN_EXE_mirror"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("sh runs");
    // Both pipes drain on threads, so a chatty child never blocks on a full pipe.
    let drain = |mut r: Box<dyn std::io::Read + Send>| {
        std::thread::spawn(move || {
            let mut buf = Vec::new();
            let _ = r.read_to_end(&mut buf);
            String::from_utf8_lossy(&buf).into_owned()
        })
    };
    let out = drain(Box::new(child.stdout.take().expect("stdout")));
    let err = drain(Box::new(child.stderr.take().expect("stderr")));
    let start = Instant::now();
    let mut timed_out = false;
    let status = loop {
        if let Some(s) = child.try_wait().expect("wait") {
            break s;
        }
        if start.elapsed() > TIME_LIMIT {
            timed_out = true;
            let _ = child.kill();
            break child.wait().expect("wait after kill");
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    Run {
        code: status.code(),
        stdout: out.join().expect("stdout reader"),
        stderr: err.join().expect("stderr reader"),
        timed_out,
    }
}

/// Whether `s` shows a NaN: the word `NaN` or `nan` (any case), not part of a longer word.
pub fn prints_nan(s: &str) -> bool {
    // An error document (`{"errors": [...]}` under `--json`) quotes the input, which may
    // say `nan`, and names the file, whose name may: only its numbers are checked.
    let text = match serde_json::from_str::<serde_json::Value>(s) {
        Ok(doc) if doc.get("errors").is_some() => doc
            .get("errors")
            .and_then(|e| e.as_array())
            .map(|es| {
                es.iter()
                    .flat_map(|e| e.as_object().into_iter().flatten())
                    .filter(|(k, _)| !matches!(k.as_str(), "message" | "notes" | "file"))
                    .map(|(_, v)| v.to_string())
                    .collect::<Vec<_>>()
                    .join(" ")
            })
            .unwrap_or_default(),
        _ => s.to_string(),
    };
    text.split(|c: char| !c.is_alphanumeric())
        .any(|w| w.eq_ignore_ascii_case("nan"))
}

/// Whether `s` is empty or only the JSON error document `--json` prints on failure.
pub fn is_empty_or_error_json(s: &str) -> bool {
    s.trim().is_empty()
        || serde_json::from_str::<serde_json::Value>(s)
            .is_ok_and(|d| d.get("errors").is_some_and(|e| e.is_array()))
}

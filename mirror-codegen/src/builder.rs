//! The `build.rs` front end: device specs in, one generated Rust file in `OUT_DIR` out.
//!
//! ```
//! # let out = std::env::temp_dir().join(format!("mirror-builder-doc-{}", std::process::id()));
//! // build.rs: device paths are relative to the crate root; the file goes to $OUT_DIR.
//! let path = mirror_codegen::Builder::new()
//!     .device("geometries/rectangular.toml")
//! #   .out_dir(&out)
//! #   .cargo_directives(false)
//!     .compile()
//!     .unwrap_or_else(|e| panic!("{e}"));
//! // lib.rs: include!(concat!(env!("OUT_DIR"), "/mirror_devices.rs"));
//! # let src = std::fs::read_to_string(&path).unwrap();
//! # assert!(src.contains("pub mod rectangular"), "{src}");
//! # std::fs::remove_dir_all(&out).unwrap();
//! ```
//!
//! (The example runs as a doc test from this crate's root, with the crate's own copy of
//! `geometries/rectangular.toml`, into a temporary folder instead of `$OUT_DIR`.)

use std::fmt;
use std::path::{Path, PathBuf};

use mirror_symbolic::FloatTy;

use crate::diagnostic::Diagnostic;
use crate::module::{derive_for, module_tokens, ModuleOptions};
use crate::spec::{load_spec, SpecLoadError};
use crate::write::{write_atomic, WriteError};

/// Why a build failed: one [`Diagnostic`] per problem. `Display` and `Debug` both render
/// them as `file:line:col: error: …` lines, so a build script that returns the error with `?`
/// prints them as the CLI does.
pub struct BuildError {
    /// The problems, located where possible.
    pub diagnostics: Vec<Diagnostic>,
}

impl BuildError {
    fn one(message: impl Into<String>) -> Self {
        BuildError {
            diagnostics: vec![Diagnostic::new(message)],
        }
    }
}

impl fmt::Display for BuildError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (i, d) in self.diagnostics.iter().enumerate() {
            if i > 0 {
                f.write_str("\n")?;
            }
            write!(f, "{d}")?;
        }
        Ok(())
    }
}

impl fmt::Debug for BuildError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        fmt::Display::fmt(self, f)
    }
}

impl std::error::Error for BuildError {}

/// The language the [`Builder`] writes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Lang {
    /// One Rust file with a module per device (default).
    #[default]
    Rust,
    /// C99: a header `<name>.h` and a source `<name>.c` per device ([`crate::emit_c_module`]).
    C,
}

/// Generates device modules at build time (prost-build style).
#[derive(Clone, Debug)]
pub struct Builder {
    devices: Vec<PathBuf>,
    out_dir: Option<PathBuf>,
    file_name: String,
    options: ModuleOptions,
    cargo_directives: bool,
    lang: Lang,
}

impl Default for Builder {
    fn default() -> Self {
        Self::new()
    }
}

impl Builder {
    /// A builder with no devices, writing `mirror_devices.rs` into `OUT_DIR`.
    pub fn new() -> Self {
        Builder {
            devices: Vec::new(),
            out_dir: None,
            file_name: "mirror_devices.rs".into(),
            options: ModuleOptions::default(),
            cargo_directives: true,
            lang: Lang::Rust,
        }
    }

    /// Writes Rust (default) or C99 ([`Lang`]); with C, [`Builder::compile`] writes a header
    /// and a source per device into the output directory and `file_name` is not used.
    pub fn lang(mut self, lang: Lang) -> Self {
        self.lang = lang;
        self
    }

    /// Adds a device spec (TOML), relative to the crate root when run from build.rs.
    pub fn device(mut self, path: impl AsRef<Path>) -> Self {
        self.devices.push(path.as_ref().to_path_buf());
        self
    }

    /// Sets the output directory (default: `$OUT_DIR`).
    pub fn out_dir(mut self, dir: impl AsRef<Path>) -> Self {
        self.out_dir = Some(dir.as_ref().to_path_buf());
        self
    }

    /// Sets the output file name (default `mirror_devices.rs`).
    pub fn file_name(mut self, name: &str) -> Self {
        self.file_name = name.to_string();
        self
    }

    /// Emits `no_std` code (math through the runtime's `libm`).
    pub fn no_std(mut self, yes: bool) -> Self {
        self.options.no_std = yes;
        self
    }

    /// Writes parameters and gains as literals in the bodies instead of naming the module's
    /// consts ([`ModuleOptions::literal_consts`]).
    pub fn literal_consts(mut self, yes: bool) -> Self {
        self.options.literal_consts = yes;
        self
    }

    /// Emits the closed loop's exact derivatives (default on; [`ModuleOptions::derivatives`]):
    /// off leaves `Plant::jacobian` and `Controller::gradient` at `None` and the module smaller.
    pub fn derivatives(mut self, yes: bool) -> Self {
        self.options.derivatives = yes;
        self
    }

    /// Emits single precision, with series branches re-derived for f32.
    pub fn f32(mut self, yes: bool) -> Self {
        self.options.float = if yes { FloatTy::F32 } else { FloatTy::F64 };
        self
    }

    /// Sets the path of the runtime crate in generated code (default `::mirror_runtime`).
    pub fn runtime_path(mut self, path: &str) -> Self {
        self.options.runtime_path = path.to_string();
        self
    }

    /// Whether to print `cargo:rerun-if-changed` lines (default: yes).
    pub fn cargo_directives(mut self, yes: bool) -> Self {
        self.cargo_directives = yes;
        self
    }

    /// The designs of the devices, in order, or every diagnostic of those that fail.
    fn designs(&self) -> Result<Vec<crate::Design>, BuildError> {
        let mut diagnostics = Vec::new();
        let mut designs = Vec::new();
        let mut names: Vec<String> = Vec::new();
        for path in &self.devices {
            if self.cargo_directives {
                println!("cargo:rerun-if-changed={}", path.display());
            }
            let shown = path.display().to_string();
            let spec = match load_spec(path) {
                Ok(s) => s,
                Err(SpecLoadError::Invalid { errors, .. }) => {
                    diagnostics.extend(errors.iter().map(|e| e.diagnostic(&shown)));
                    continue;
                }
                Err(e) => {
                    diagnostics.push(Diagnostic::new(e.to_string()).in_file(&shown));
                    continue;
                }
            };
            if names.contains(&spec.name) {
                diagnostics.push(
                    Diagnostic::new(format!("a device named `{}` was already added", spec.name))
                        .in_file(&shown),
                );
                continue;
            }
            names.push(spec.name.clone());
            match derive_for(&spec, &self.options) {
                Ok(d) => {
                    let fails = d.failure_errors();
                    if !fails.is_empty() {
                        diagnostics.extend(fails.iter().map(|f| f.diagnostic(&shown)));
                        continue;
                    }
                    designs.push(d);
                }
                Err(es) => diagnostics.extend(es.iter().map(|e| e.diagnostic(&shown))),
            }
        }
        if !diagnostics.is_empty() {
            return Err(BuildError { diagnostics });
        }
        Ok(designs)
    }

    /// The generated Rust source, without writing it.
    pub fn generate(&self) -> Result<String, BuildError> {
        let items: Vec<_> = self
            .designs()?
            .iter()
            .map(|d| module_tokens(d, &self.options))
            .collect();
        let file = quote::quote!(#(#items)*);
        mirror_symbolic::format_items(&file)
            .map_err(|e| BuildError::one(format!("generated code does not parse (a bug): {e}")))
    }

    /// The generated C of every device, without writing it ([`crate::emit_c_module`]).
    pub fn generate_c(&self) -> Result<Vec<crate::CModule>, BuildError> {
        Ok(self
            .designs()?
            .iter()
            .map(|d| crate::emit_c_module(d, self.options.float, self.options.derivatives))
            .collect())
    }

    /// Generates and writes the file (only when its content changed); returns its path. With
    /// [`Lang::C`], writes `<name>.h` and `<name>.c` per device and returns the directory.
    pub fn compile(self) -> Result<PathBuf, BuildError> {
        let dir = match &self.out_dir {
            Some(d) => d.clone(),
            None => PathBuf::from(std::env::var_os("OUT_DIR").ok_or_else(|| {
                BuildError::one("OUT_DIR is not set: call .out_dir(..) outside build scripts")
            })?),
        };
        let inputs: Vec<&Path> = self.devices.iter().map(PathBuf::as_path).collect();
        let write = |path: &Path, text: &str| {
            write_if_changed_from(path, text, &inputs).map_err(|e| BuildError::one(e.to_string()))
        };
        if self.lang == Lang::C {
            for c in self.generate_c()? {
                write(&dir.join(&c.header_name), &c.header)?;
                let source = c.header_name.trim_end_matches(".h").to_string() + ".c";
                write(&dir.join(source), &c.source)?;
            }
            return Ok(dir);
        }
        let src = self.generate()?;
        let path = dir.join(&self.file_name);
        write(&path, &src)?;
        Ok(path)
    }
}

/// Writes `content` to `path` through [`write_atomic`] (folders created as needed), and only
/// if it differs from what is there.
pub fn write_if_changed(path: &Path, content: &str) -> Result<(), WriteError> {
    write_if_changed_from(path, content, &[])
}

/// [`write_if_changed`], refusing to write over any of `inputs`.
fn write_if_changed_from(path: &Path, content: &str, inputs: &[&Path]) -> Result<(), WriteError> {
    if std::fs::metadata(path).is_ok_and(|m| m.is_file())
        && std::fs::read(path).is_ok_and(|old| old == content.as_bytes())
    {
        return Ok(());
    }
    if let Some(dir) = path.parent() {
        if !dir.as_os_str().is_empty() {
            std::fs::create_dir_all(dir).map_err(|source| WriteError::Io {
                path: path.to_path_buf(),
                source,
            })?;
        }
    }
    write_atomic(path, content.as_bytes(), inputs)
}

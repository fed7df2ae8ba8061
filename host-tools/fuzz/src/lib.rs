//! The parsers under fuzz, from the very source files the binaries build: the runner's file
//! rules, `runner.toml` and URDF loader (`rt-runner/src/`), the host tools' path files, grasp
//! files and anchor instances (`host-tools/src/`). The few items those files take from the rest of their
//! crates are restated below with the same values.
#![allow(missing_docs, dead_code)]

#[path = "../../../rt-runner/src/files.rs"]
pub mod files;

#[path = "../../../rt-runner/src/config.rs"]
pub mod config;

#[path = "../../../rt-runner/src/urdf.rs"]
pub mod urdf;

#[path = "../../src/anchor.rs"]
pub mod anchor;

#[path = "../../src/pathfile.rs"]
pub mod pathfile;

#[path = "../../src/grasp_file.rs"]
pub mod grasp_file;

/// `toptrack_rt::messages::MAX_DOF` (that module needs iceoryx2).
pub mod messages {
    pub const MAX_DOF: usize = 8;
}

/// The items of `toptrack_tools::input` that the path-file and anchor parsers use.
pub mod input {
    pub use crate::files::{InputKind, read_text};

    /// `toptrack_tools::input::N_STAGES`.
    pub const N_STAGES: std::ops::RangeInclusive<usize> = 2..=toptrack_core::table::MAX_STAGES;
    /// `toptrack_tools::input::MAX_GRAVITY`.
    pub const MAX_GRAVITY: f64 = 100.0;

    pub fn num(v: f64) -> String {
        crate::config::short_number(v)
    }

    pub trait BadInputExt<T> {
        fn bad_input(self) -> anyhow::Result<T>;
    }

    impl<T, E: Into<anyhow::Error>> BadInputExt<T> for Result<T, E> {
        fn bad_input(self) -> anyhow::Result<T> {
            self.map_err(Into::into)
        }
    }
}

/// `toptrack_tools::problem`'s path type.
pub mod problem {
    pub const MAX_KNOTS: usize = 64;
    pub type HostPath<const D: usize> = toptrack_core::path::PiecewiseCubic<D, MAX_KNOTS>;
}

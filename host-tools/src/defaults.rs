//! The built-in defaults, compiled into the binary so that the tools work from any directory:
//! the thesis robot (Denso VS-060) and the thesis path (Chapter 6).

/// The default robot's URDF (`host-tools/models/denso_vs060.urdf`).
pub const ROBOT_URDF: &str = include_str!("../models/denso_vs060.urdf");

/// The default robot's name in reports.
pub const ROBOT_NAME: &str = "denso_vs060 (built-in)";

/// The default path file (`host-tools/paths/thesis_ch6.toml`).
pub const PATH_TOML: &str = include_str!("../paths/thesis_ch6.toml");

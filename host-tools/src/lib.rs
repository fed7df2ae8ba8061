//! Library side of the `toptrack` host tools: one module per subcommand, plus the loaders
//! they share, so integration tests can call them without spawning the binary.

pub mod anchor;
pub mod bench;
pub mod coverage;
pub mod defaults;
pub mod demo;
pub mod demo_plot;
pub mod dispatch;
pub mod experiment;
pub mod grasp;
pub mod grasp_file;
pub mod input;
pub mod inspect;
pub mod limits;
pub mod motion;
pub mod pathfile;
pub mod plan;
pub mod planar;
pub mod plot;
pub mod plot_table;
pub mod problem;
pub mod rnea;
pub mod sim_robot;
pub mod simulate;
pub mod socp;
pub mod solve;
pub mod table_io;
pub mod table_summary;
pub mod task_space;
pub mod trajectory;
/// URDF loading lives in the runner library (the runner needs it too); re-exported so
/// `crate::urdf` keeps working here.
pub use toptrack_rt::urdf;

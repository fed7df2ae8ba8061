//! Table files on disk: bounded reads with clear errors, and loading a table for a
//! given robot model (the model hash must match: a table never drives another robot).
//!
//! `toptrack plan` writes with [`write_output`](crate::input::write_output); `toptrack inspect`
//! reads with [`read_table`];
//! `toptrack simulate --table` (and any other consumer that has a robot model) calls
//! [`load_table_for_robot`] or [`load_table_for_chain`].

use std::path::{Path, PathBuf};

use anyhow::{Result, anyhow};
use toptrack_core::dynamics::Robot;
use toptrack_core::table::{TableError, TableView};

use crate::input::{InputKind, ensure_input, read_bounded};
use crate::urdf::UrdfChain;

/// Write table `bytes` to `path`, a file the caller named, atomically
/// ([`write_output`](crate::input::write_output): temporary file, `fsync`, `rename`; a device,
/// a FIFO or a directory at `path` is refused, a symlink written through; on any error `path` is
/// left as it was). Commands with input files use `write_output` with their inputs.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    crate::input::write_output(path, bytes, &crate::input::named_output("table", &[]))?;
    Ok(())
}

/// Read a table file (a regular file of at most [`InputKind::Table`]'s size limit: a device,
/// a FIFO or an oversized file is refused before it is read) and validate it
/// ([`TableView::parse`]); errors name the file and say what is wrong with it.
pub fn read_table(path: &Path) -> Result<Vec<u8>> {
    let bytes = read_bounded(path, InputKind::Table)?;
    if let Err(e) = TableView::parse(&bytes) {
        return Err(anyhow::Error::new(e).context(format!(
            "table file {} is not a valid table",
            path.display()
        )));
    }
    Ok(bytes)
}

/// A table read from disk, validated, and checked against a robot model.
#[derive(Debug, Clone)]
pub struct LoadedTable {
    /// Where it was read from.
    pub path: PathBuf,
    /// The whole file (validated).
    pub bytes: Vec<u8>,
}

impl LoadedTable {
    /// The validated view of the bytes (parsing again is O(len), ≈ µs).
    pub fn view(&self) -> Result<TableView<'_>, TableError> {
        TableView::parse(&self.bytes)
    }
}

/// Lowercase hex of a hash.
pub fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

/// Read `table`, validate it, and check that it was planned for `robot` (model hash) with
/// the robot's joint count. `robot_label` (a URDF path or name) goes into the messages.
pub fn load_table_for_robot<const D: usize>(
    table: &Path,
    robot: &Robot<D>,
    robot_label: &str,
) -> Result<LoadedTable> {
    table_for_robot(table, read_table(table)?, robot, robot_label)
}

/// [`load_table_for_robot`] on the `bytes` already read from `table` (by [`read_table`]).
pub fn table_for_robot<const D: usize>(
    table: &Path,
    bytes: Vec<u8>,
    robot: &Robot<D>,
    robot_label: &str,
) -> Result<LoadedTable> {
    let view = TableView::parse(&bytes)?;
    check_robot(table, &view, &robot.model_hash(), D, robot_label)?;
    Ok(LoadedTable {
        path: table.to_path_buf(),
        bytes,
    })
}

/// [`load_table_for_robot`] for a URDF chain: the model is built exactly as `toptrack plan`
/// builds it, under the gravity the table records ([`TableView::gravity`]), so the model hash
/// compares the links and joints.
pub fn load_table_for_chain(
    table: &Path,
    chain: &UrdfChain,
    robot_label: &str,
) -> Result<LoadedTable> {
    let bytes = read_table(table)?;
    let view = TableView::parse(&bytes)?;
    let hash = crate::plan::chain_model_hash(chain, view.gravity())
        .map_err(|e| anyhow!("robot {robot_label}: {e}"))?;
    check_robot(table, &view, &hash, chain.dof(), robot_label)?;
    Ok(LoadedTable {
        path: table.to_path_buf(),
        bytes,
    })
}

fn check_robot(
    table: &Path,
    view: &TableView<'_>,
    model_hash: &[u8; 32],
    dof: usize,
    robot_label: &str,
) -> Result<()> {
    ensure_input!(
        view.dof() == dof,
        "table {} was planned for a robot with {} joints, robot {robot_label} has {dof}: \
             re-plan with `toptrack plan --robot {robot_label} …`",
        table.display(),
        view.dof()
    );
    ensure_input!(
        view.check_model_hash(model_hash).is_ok(),
        "table {} was planned for robot hash {}, this robot model ({robot_label}) hashes to \
             {}: re-plan with `toptrack plan --robot {robot_label} …`",
        table.display(),
        hex(view.model_hash()),
        hex(model_hash)
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_invalid_table_is_bad_input_naming_the_file() {
        let dir = std::env::temp_dir().join(format!("toptrack-io-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("a.topt");
        std::fs::write(&p, b"two").unwrap();
        let err = read_table(&p).unwrap_err();
        let msg = format!("{err:#}");
        assert!(
            msg.contains("not a valid table") && msg.contains("a.topt"),
            "{msg}"
        );
        assert_eq!(crate::input::exit_code(&err), 2);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}

//! Table files on disk: atomic writes, reads with clear errors, and loading a table for a
//! given robot model (the model hash must match: a table never drives another robot).
//!
//! `toptrack plan` writes with [`write_atomic`]; `toptrack inspect` reads with [`read_table`];
//! `toptrack simulate --table` (and any other consumer that has a robot model) calls
//! [`load_table_for_robot`] or [`load_table_for_chain`].

use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, anyhow, bail};
use toptrack_core::dynamics::Robot;
use toptrack_core::table::{TableError, TableView};

use crate::urdf::UrdfChain;

/// Write `bytes` to `path` atomically: a temporary file in the same directory, `fsync`, then
/// `rename` over `path` (and `fsync` of the directory). On any error the temporary file is
/// removed and `path` is left as it was: never a half-written table.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let name = path
        .file_name()
        .ok_or_else(|| anyhow!("{}: not a file name", path.display()))?
        .to_string_lossy()
        .into_owned();
    let tmp = dir.join(format!(".{name}.tmp-{}", std::process::id()));
    let result = (|| -> Result<()> {
        let mut f = fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&tmp)
            .with_context(|| format!("cannot create {}", tmp.display()))?;
        f.write_all(bytes)
            .with_context(|| format!("cannot write {}", tmp.display()))?;
        f.sync_all()
            .with_context(|| format!("cannot sync {}", tmp.display()))?;
        drop(f);
        fs::rename(&tmp, path)
            .with_context(|| format!("cannot rename {} to {}", tmp.display(), path.display()))?;
        // Make the rename itself durable (best effort: not every filesystem allows it).
        if let Ok(d) = fs::File::open(&dir) {
            let _ = d.sync_all();
        }
        Ok(())
    })();
    if result.is_err() {
        let _ = fs::remove_file(&tmp);
    }
    result
}

/// Read a table file and validate it ([`TableView::parse`]); errors name the file and say
/// what is wrong with it.
pub fn read_table(path: &Path) -> Result<Vec<u8>> {
    let bytes =
        fs::read(path).with_context(|| format!("cannot read table file {}", path.display()))?;
    if let Err(e) = TableView::parse(&bytes) {
        bail!("table file {} is not a valid table: {e}", path.display());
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
    if view.dof() != dof {
        bail!(
            "table {} was planned for a robot with {} joints, robot {robot_label} has {dof}: \
             re-plan with `toptrack plan --robot {robot_label} …`",
            table.display(),
            view.dof()
        );
    }
    if view.check_model_hash(model_hash).is_err() {
        bail!(
            "table {} was planned for robot hash {}, this robot model ({robot_label}) hashes to \
             {}: re-plan with `toptrack plan --robot {robot_label} …`",
            table.display(),
            hex(view.model_hash()),
            hex(model_hash)
        );
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn atomic_write_replaces_and_leaves_no_temp() {
        let dir = std::env::temp_dir().join(format!("toptrack-io-{}", std::process::id()));
        fs::create_dir_all(&dir).unwrap();
        let p = dir.join("a.topt");
        write_atomic(&p, b"one").unwrap();
        write_atomic(&p, b"two").unwrap();
        assert_eq!(fs::read(&p).unwrap(), b"two");
        let names: Vec<_> = fs::read_dir(&dir)
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(names.len(), 1, "{names:?}");
        assert!(write_atomic(&dir.join("missing/a.topt"), b"x").is_err());
        let err = read_table(&p).unwrap_err().to_string();
        assert!(err.contains("not a valid table"), "{err}");
        fs::remove_dir_all(&dir).unwrap();
    }
}

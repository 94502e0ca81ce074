//! The ament index, as `ros2 run` and `ros2 launch` read it: every prefix of
//! `AMENT_PREFIX_PATH` that has `share/ament_index/resource_index/packages/PKG` holds package
//! PKG, its executables in `PREFIX/lib/PKG/`, its shared files in `PREFIX/share/PKG/`. The first
//! prefix that has a package wins, as in ament_index_python.

use std::path::{Path, PathBuf};

/// The prefixes to look in, in order.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct AmentIndex {
    prefixes: Vec<PathBuf>,
}

impl AmentIndex {
    /// The index of `AMENT_PREFIX_PATH` (none when it is unset).
    pub fn from_env() -> AmentIndex {
        AmentIndex::from_path_list(&std::env::var_os("AMENT_PREFIX_PATH").unwrap_or_default())
    }

    /// The index of a `:`-separated prefix list (empty entries skipped).
    pub fn from_path_list(list: &std::ffi::OsStr) -> AmentIndex {
        AmentIndex {
            prefixes: std::env::split_paths(list)
                .filter(|p| !p.as_os_str().is_empty())
                .collect(),
        }
    }

    pub fn prefixes(&self) -> &[PathBuf] {
        &self.prefixes
    }

    /// The prefix that holds package `pkg`.
    pub fn prefix_of(&self, pkg: &str) -> Option<&Path> {
        self.prefixes
            .iter()
            .find(|p| {
                p.join("share/ament_index/resource_index/packages")
                    .join(pkg)
                    .is_file()
            })
            .map(PathBuf::as_path)
    }

    /// `$(find-pkg-share pkg)`: `PREFIX/share/pkg`.
    pub fn share(&self, pkg: &str) -> Option<PathBuf> {
        self.prefix_of(pkg).map(|p| p.join("share").join(pkg))
    }

    /// `ros2 run pkg exec`'s executable: `PREFIX/lib/pkg/exec`, if the package is installed and
    /// has it.
    pub fn executable(&self, pkg: &str, exec: &str) -> Option<PathBuf> {
        let path = self.prefix_of(pkg)?.join("lib").join(pkg).join(exec);
        path.is_file().then_some(path)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A prefix with package `pkg` in its index, and `lib/pkg/exec` if `exec` is given.
    fn install(root: &Path, prefix: &str, pkg: &str, exec: Option<&str>) -> PathBuf {
        let p = root.join(prefix);
        let index = p.join("share/ament_index/resource_index/packages");
        std::fs::create_dir_all(&index).unwrap();
        std::fs::write(index.join(pkg), "").unwrap();
        std::fs::create_dir_all(p.join("share").join(pkg)).unwrap();
        if let Some(e) = exec {
            std::fs::create_dir_all(p.join("lib").join(pkg)).unwrap();
            std::fs::write(p.join("lib").join(pkg).join(e), "").unwrap();
        }
        p
    }

    #[test]
    fn the_first_prefix_with_the_package_wins() {
        let root = std::env::temp_dir().join(format!("kohonav_ament_{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&root);
        let a = install(&root, "a", "kohonav_simulator", Some("kohonav_simulator"));
        let b = install(&root, "b", "kohonav_simulator", Some("kohonav_simulator"));
        let c = install(&root, "c", "kohonav", None);
        let list = std::env::join_paths([&a, &b, &c]).unwrap();
        let index = AmentIndex::from_path_list(&list);
        assert_eq!(index.prefix_of("kohonav_simulator"), Some(a.as_path()));
        assert_eq!(
            index.executable("kohonav_simulator", "kohonav_simulator"),
            Some(a.join("lib/kohonav_simulator/kohonav_simulator"))
        );
        assert_eq!(index.executable("kohonav_simulator", "other"), None);
        assert_eq!(index.share("kohonav"), Some(c.join("share/kohonav")));
        assert_eq!(index.executable("kohonav", "kohonav"), None);
        assert_eq!(index.share("kohonav_controller"), None);
        let empty = AmentIndex::from_path_list(std::ffi::OsStr::new("::"));
        assert!(empty.prefixes().is_empty());
        std::fs::remove_dir_all(&root).unwrap();
    }
}

//! A private `XDG_RUNTIME_DIR` for Mesa's drivers, which warn on every start without one: one
//! folder per user under the temporary directory (`panonav-xdg-<uid>`, mode 0700), made once
//! and reused, so that runs leave no folder each behind.

use std::path::PathBuf;

/// Sets `XDG_RUNTIME_DIR` to the private folder unless it is set; the folder in use, or `None`
/// when none could be made (then Mesa only warns; elsewhere than Linux it is never made). Call
/// it before other threads start: setting an environment variable while other threads read
/// the environment is not safe (the tests, which cannot, call it before their first renderer).
pub fn ensure_runtime_dir() -> Option<PathBuf> {
    if let Some(d) = std::env::var_os("XDG_RUNTIME_DIR") {
        return Some(d.into());
    }
    let dir = private_dir()?;
    std::env::set_var("XDG_RUNTIME_DIR", &dir);
    Some(dir)
}

#[cfg(target_os = "linux")]
fn private_dir() -> Option<PathBuf> {
    use std::os::unix::fs::{DirBuilderExt, MetadataExt, PermissionsExt};
    // the user id from the process's own /proc entry, no libc call needed
    let uid = std::fs::metadata("/proc/self").ok()?.uid();
    let dir = std::env::temp_dir().join(format!("panonav-xdg-{uid}"));
    // made private from the start (no window in which others could write into it)
    match std::fs::DirBuilder::new().mode(0o700).create(&dir) {
        Ok(()) => {}
        Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {}
        Err(_) => return None,
    }
    // a folder of that name made by someone else is not ours to use
    let md = std::fs::symlink_metadata(&dir).ok()?;
    if !md.is_dir() || md.uid() != uid {
        return None;
    }
    std::fs::set_permissions(&dir, std::fs::Permissions::from_mode(0o700)).ok()?;
    Some(dir)
}

#[cfg(not(target_os = "linux"))]
fn private_dir() -> Option<PathBuf> {
    None
}

#[cfg(test)]
mod tests {
    #[cfg(target_os = "linux")]
    #[test]
    fn the_folder_is_the_users_own_and_private() {
        use std::os::unix::fs::{MetadataExt, PermissionsExt};
        let d = super::private_dir().expect("a private folder");
        let md = std::fs::metadata(&d).unwrap();
        assert_eq!(md.permissions().mode() & 0o777, 0o700);
        assert_eq!(md.uid(), std::fs::metadata("/proc/self").unwrap().uid());
        // made once: the same folder again
        assert_eq!(super::private_dir(), Some(d));
    }
}

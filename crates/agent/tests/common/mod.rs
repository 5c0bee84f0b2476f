//! Helpers shared by the agent's integration tests.
#![allow(dead_code)]

/// Gives the process a private 0700 XDG_RUNTIME_DIR when it has none (Mesa warns without one).
pub fn xdg() {
    if std::env::var_os("XDG_RUNTIME_DIR").is_none() {
        let d = std::env::temp_dir().join("panonav-test-xdg");
        let _ = std::fs::create_dir_all(&d);
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            let _ = std::fs::set_permissions(&d, std::fs::Permissions::from_mode(0o700));
        }
        std::env::set_var("XDG_RUNTIME_DIR", &d);
    }
}

//! Helpers the binary's integration tests share.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::Command;

pub const PELT: &str = env!("CARGO_BIN_EXE_pelt");

/// A small furry sphere: quick to render, with hair over surface and edges.
pub const SMALL: &str = r#"
[camera]
position = [0.0, 0.0, 4.0]
look_at = [0.0, 0.0, 0.0]
fov = 35.0
resolution = [96, 80]

[ambient]
intensity = 0.2

[[distant_light]]
direction = [0.3, -0.5, -1.0]
intensity = 1.5

[[sphere]]
name = "ball"
center = [0.0, 0.0, 0.0]
radius = 0.7
color = [0.1, 0.08, 0.06]

[[groom]]
surface = "ball"
count = 3000
seed = 11
length = 0.3
root_width = 0.0004
tip_width = 0.0001
jitter = 0.3
gravity = 0.4
root_color = [0.2, 0.1, 0.05]
tip_color = [0.9, 0.7, 0.5]
color_variation = 0.2
"#;

pub struct Dir(pub PathBuf);

impl Dir {
    pub fn new(name: &str) -> Dir {
        let d = std::env::temp_dir().join(format!("pelt-cli-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        Dir(d)
    }
    pub fn path(&self, f: &str) -> PathBuf {
        self.0.join(f)
    }
    pub fn write(&self, f: &str, text: &str) -> PathBuf {
        let p = self.path(f);
        std::fs::write(&p, text).unwrap();
        p
    }
    /// Files in the folder other than the given inputs.
    pub fn outputs(&self, inputs: &[&str]) -> Vec<String> {
        let mut v: Vec<String> = std::fs::read_dir(&self.0)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .filter(|n| !inputs.contains(&n.as_str()))
            .collect();
        v.sort();
        v
    }
}

impl Drop for Dir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

pub fn pelt(args: &[&str]) -> (i32, String) {
    let out = Command::new(PELT).args(args).output().unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

pub fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// `../shared/data/real`, or `None` (and a note) when it is not beside the
/// checkout. CI sets `PELT_REQUIRE_SHARED`, and there a missing folder fails.
pub fn shared() -> Option<PathBuf> {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/real");
    if root.is_dir() {
        return Some(root);
    }
    assert!(
        std::env::var_os("PELT_REQUIRE_SHARED").is_none(),
        "../shared/data/real is missing and PELT_REQUIRE_SHARED is set"
    );
    eprintln!("skipped: this test reads ../shared/data/real, which is not beside the checkout");
    None
}

/// Whether a Python with usd-core is there for the USD reader: the one
/// `PELT_PYTHON` names, else `target/py-venv` (which `scripts/test`
/// builds). Sets `PELT_PYTHON` for the binaries the test runs. Without
/// one the caller skips, unless `PELT_REQUIRE_USD` is set.
pub fn usd_python() -> bool {
    static SETUP: std::sync::Once = std::sync::Once::new();
    SETUP.call_once(|| {
        let venv = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../target/py-venv/bin/python");
        if std::env::var_os("PELT_PYTHON").is_none() && venv.exists() {
            // SAFETY: set once, before the test starts any process.
            unsafe { std::env::set_var("PELT_PYTHON", venv) };
        }
    });
    let ok = pelt_strands::usd::available();
    if !ok {
        assert!(
            std::env::var_os("PELT_REQUIRE_USD").is_none(),
            "PELT_REQUIRE_USD is set but {:?} has no usd-core",
            pelt_strands::usd::python()
        );
        eprintln!("skipped: no Python with usd-core (set PELT_PYTHON)");
    }
    ok
}

//! The Python side of the interoperability tests: each ecosystem's real parser in its own
//! virtual environment under `target/py/<name>`, created on first use (`python3 -m venv`, then
//! `pip install` of one pinned package from PyPI) and reused while its marker names the same
//! requirement. The scripts it runs are committed beside this file.
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::Mutex;

/// One venv is built at a time (two tests asking for one must not both install it).
static BUILDING: Mutex<()> = Mutex::new(());

fn target_dir() -> PathBuf {
    std::env::var_os("CARGO_TARGET_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("../target"))
}

/// The Python interpreter of venv `name` with `requirement` installed.
pub fn venv(name: &str, requirement: &str) -> PathBuf {
    let _one = BUILDING.lock().unwrap_or_else(|e| e.into_inner());
    let dir = target_dir().join("py").join(name);
    let python = dir.join("bin/python");
    let marker = dir.join(".robota-requirement");
    if python.exists() && std::fs::read_to_string(&marker).is_ok_and(|m| m == requirement) {
        return python;
    }
    let _ = std::fs::remove_dir_all(&dir);
    run(Command::new("python3").arg("-m").arg("venv").arg(&dir));
    run(Command::new(&python)
        .args([
            "-m",
            "pip",
            "install",
            "--quiet",
            "--disable-pip-version-check",
        ])
        .arg(requirement));
    std::fs::write(&marker, requirement).expect("venv marker");
    python
}

fn run(cmd: &mut Command) {
    let out = cmd.output().unwrap_or_else(|e| {
        panic!("{cmd:?} did not start: {e} (scripts/test.sh installs python3-venv)")
    });
    assert!(
        out.status.success(),
        "{cmd:?} failed:\n{}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
}

/// Runs `script` (a file beside this one) with `python` and the arguments; its stdout as JSON.
pub fn script(python: &Path, script: &str, args: &[&Path]) -> serde_json::Value {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("interop")
        .join(script);
    let out = Command::new(python)
        .arg(&path)
        .args(args)
        .output()
        .unwrap_or_else(|e| panic!("{} did not start: {e}", path.display()));
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{script} failed:\n{stdout}\n{stderr}");
    serde_json::from_str(&stdout)
        .unwrap_or_else(|e| panic!("{script} printed no JSON ({e}): {stdout}\n{stderr}"))
}

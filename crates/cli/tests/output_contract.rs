//! The output contract from the command line: sosh replaces only files it wrote, refuses
//! inputs inside its outputs, never follows a planted symlink, and a failed write to the
//! terminal or a file-size limit ends the command cleanly.

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

const BIN: &str = env!("CARGO_BIN_EXE_sosh");

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("sosh-contract-{name}-{}", std::process::id()));
    std::fs::remove_dir_all(&dir).ok();
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// A small, fast copy of the paper's config at `path`.
fn small_config(path: &Path) {
    let text = std::fs::read_to_string(root().join("configs/paper.toml")).unwrap();
    std::fs::write(path, text).unwrap();
}

fn sosh(args: &[&std::ffi::OsStr]) -> Output {
    Command::new(BIN)
        .args(args)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .output()
        .unwrap()
}

fn run(config: &Path, out: &Path, extra: &[&str]) -> Output {
    let mut args: Vec<&std::ffi::OsStr> = vec![
        "run".as_ref(),
        config.as_os_str(),
        "--out".as_ref(),
        out.as_os_str(),
    ];
    args.extend(
        ["--trials", "2", "--no-trajectories"]
            .iter()
            .chain(extra)
            .map(|s| std::ffi::OsStr::new(*s)),
    );
    sosh(&args)
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// One line, no panic, the given exit code.
fn refused(o: &Output, code: i32, needle: &str) {
    let err = stderr(o);
    assert_eq!(o.status.code(), Some(code), "{err}");
    assert!(!err.contains("panicked"), "{err}");
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(err.contains(needle), "expected {needle:?} in {err}");
}

#[test]
fn user_files_beside_results_are_listed_refused_and_kept() {
    let dir = scratch("user");
    let config = dir.join("paper.toml");
    small_config(&config);
    let out = dir.join("out");
    assert!(run(&config, &out, &[]).status.success());
    assert!(out.join("sosh-manifest.json").is_file());
    std::fs::write(out.join("notes.txt"), "mine").unwrap();
    std::fs::create_dir(out.join("analysis")).unwrap();
    std::fs::write(out.join("analysis/a.py"), "mine").unwrap();
    let before = std::fs::read(out.join("summary.parquet")).unwrap();
    let o = run(&config, &out, &["--seed", "9"]);
    refused(&o, 2, "notes.txt");
    assert!(stderr(&o).contains("analysis/"));
    assert_eq!(std::fs::read(out.join("summary.parquet")).unwrap(), before);
    // --force writes beside them; they stay.
    let o = run(&config, &out, &["--seed", "9", "--force"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_ne!(std::fs::read(out.join("summary.parquet")).unwrap(), before);
    assert_eq!(
        std::fs::read_to_string(out.join("notes.txt")).unwrap(),
        "mine"
    );
    assert_eq!(
        std::fs::read_to_string(out.join("analysis/a.py")).unwrap(),
        "mine"
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn inputs_inside_the_output_are_refused_before_computing() {
    let dir = scratch("inputs");
    let out = dir.join("out");
    std::fs::create_dir_all(&out).unwrap();
    let config = out.join("paper.toml");
    small_config(&config);
    for extra in [&[][..], &["--force"][..]] {
        let o = run(&config, &out, extra);
        refused(&o, 2, "an input of this run");
        assert!(config.is_file());
    }
    // calibrate may not write over its own config, nor into a folder.
    let detect = dir.join("detect.toml");
    std::fs::copy(root().join("configs/detect.toml"), &detect).unwrap();
    for (target, needle) in [
        (detect.clone(), "input of this run"),
        (dir.clone(), "not a file"),
    ] {
        let o = sosh(&[
            "calibrate".as_ref(),
            detect.as_os_str(),
            "--out".as_ref(),
            target.as_os_str(),
            "--trials".as_ref(),
            "1".as_ref(),
        ]);
        refused(&o, 2, needle);
    }
    let names: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert!(names.iter().all(|n| !n.contains(".tmp")), "{names:?}");
    // Nor over a file it did not write.
    let foreign = dir.join("thesis.toml");
    std::fs::write(&foreign, "mine").unwrap();
    let o = sosh(&[
        "calibrate".as_ref(),
        detect.as_os_str(),
        "--out".as_ref(),
        foreign.as_os_str(),
    ]);
    refused(&o, 2, "not a file of this kind");
    assert_eq!(std::fs::read_to_string(&foreign).unwrap(), "mine");
    // Usage errors of calibrate exit 2.
    let o = sosh(&[
        "calibrate".as_ref(),
        detect.as_os_str(),
        "--out".as_ref(),
        dir.join("t.toml").as_os_str(),
        "--trials".as_ref(),
        "0".as_ref(),
    ]);
    refused(&o, 2, "--trials");
    let paper = root().join("configs/paper.toml");
    let o = sosh(&[
        "calibrate".as_ref(),
        paper.as_os_str(),
        "--out".as_ref(),
        dir.join("t.toml").as_os_str(),
    ]);
    refused(&o, 2, "detection");
    std::fs::remove_dir_all(&dir).ok();
}

#[cfg(unix)]
#[test]
fn planted_symlinks_are_never_followed() {
    use std::os::unix::fs::symlink;
    let dir = scratch("links");
    let config = dir.join("paper.toml");
    small_config(&config);
    let victim = dir.join("victim.txt");
    std::fs::write(&victim, "precious").unwrap();
    symlink(&victim, dir.join(".out.lock")).unwrap();
    refused(&run(&config, &dir.join("out"), &[]), 2, "lock file");
    assert_eq!(std::fs::read_to_string(&victim).unwrap(), "precious");
    let real = dir.join("real");
    std::fs::create_dir(&real).unwrap();
    symlink(&real, dir.join("link")).unwrap();
    refused(&run(&config, &dir.join("link"), &[]), 2, "symbolic link");
    assert!(
        std::fs::symlink_metadata(dir.join("link"))
            .unwrap()
            .is_symlink()
    );
    symlink(dir.join("nowhere"), dir.join("dangling")).unwrap();
    refused(
        &run(&config, &dir.join("dangling"), &[]),
        2,
        "symbolic link",
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_full_stdout_ends_with_exit_1_and_the_results_stay() {
    let dir = scratch("full");
    let config = dir.join("paper.toml");
    small_config(&config);
    let out = dir.join("out");
    let full = std::fs::OpenOptions::new()
        .write(true)
        .open("/dev/full")
        .unwrap();
    let o = Command::new(BIN)
        .arg("run")
        .arg(&config)
        .arg("--out")
        .arg(&out)
        .args(["--trials", "2", "--no-trajectories", "--json"])
        .stdout(full)
        .stderr(Stdio::piped())
        .output()
        .unwrap();
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(!err.contains("panicked"), "{err}");
    assert_eq!(
        err.lines().last(),
        Some("error: writing to stdout failed; the results were written")
    );
    assert!(out.join("summary.parquet").is_file());
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_file_size_limit_is_reported_and_cleaned_up() {
    let dir = scratch("fsize");
    let config = dir.join("paper.toml");
    small_config(&config);
    let out = dir.join("out");
    // 64 KiB: the parquet files and figures of a run do not fit.
    let o = Command::new("sh")
        .arg("-c")
        .arg(format!(
            "ulimit -f 128; exec \"{BIN}\" run \"{}\" --out \"{}\" --trials 2",
            config.display(),
            out.display()
        ))
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .output()
        .unwrap();
    let err = stderr(&o);
    // Handled like SIGTERM: exit 128 + SIGXFSZ (25) with the interrupt message, or the
    // failed write's error (1), never killed by the signal.
    assert!(
        matches!(o.status.code(), Some(1 | 153)),
        "{:?}: {err}",
        o.status
    );
    assert!(
        err.lines().last().is_some_and(
            |l| l.starts_with("interrupted: no output written") || l.starts_with("error:")
        ),
        "{err}"
    );
    assert!(!err.contains("panicked"), "{err}");
    assert!(!out.exists(), "{err}");
    let names: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(names, ["paper.toml"], "{err}");
    std::fs::remove_dir_all(&dir).ok();
}

//! The command line's output folders: complete or untouched after SIGKILL and SIGINT at
//! random moments, locked against concurrent runs, and exit codes per kind of failure.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

const BIN: &str = env!("CARGO_BIN_EXE_sosh");

fn paper_config() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/paper.toml")
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("sosh-outputs-{name}-{}", std::process::id()));
    std::fs::remove_dir_all(&dir).ok();
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn run_cmd(out: &Path, seed: u64, trials: usize) -> Command {
    let mut c = Command::new(BIN);
    c.arg("run")
        .arg(paper_config())
        .arg("--out")
        .arg(out)
        .args(["--seed", &seed.to_string(), "--trials", &trials.to_string()])
        // Trajectory figures and the animation would dominate a debug run.
        .arg("--no-trajectories")
        .stdout(Stdio::null())
        .stderr(Stdio::piped());
    c
}

fn run(out: &Path, seed: u64, trials: usize) -> Output {
    run_cmd(out, seed, trials).output().unwrap()
}

/// Every file of a folder with its bytes.
fn snapshot(dir: &Path) -> BTreeMap<String, Vec<u8>> {
    std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap())
        .map(|e| {
            (
                e.file_name().to_string_lossy().into_owned(),
                std::fs::read(e.path()).unwrap(),
            )
        })
        .collect()
}

/// Equal up to `run.json`, whose timings differ between identical runs, and the manifest
/// holding its checksum.
fn same_results(a: &BTreeMap<String, Vec<u8>>, b: &BTreeMap<String, Vec<u8>>) -> bool {
    a.keys().eq(b.keys())
        && a.iter()
            .all(|(k, v)| k == "run.json" || k == "sosh-manifest.json" || b[k] == *v)
}

fn leftovers(parent: &Path) -> Vec<String> {
    std::fs::read_dir(parent)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with('.'))
        .collect()
}

fn signal(child: &Child, sig: &str) {
    let ok = Command::new("kill")
        .args([sig, &child.id().to_string()])
        .status()
        .unwrap()
        .success();
    assert!(ok, "kill {sig} failed");
}

#[test]
fn killed_runs_leave_the_old_or_the_new_complete_set() {
    let dir = scratch("kill");
    let out = dir.join("out");
    assert!(run(&out, 1, 2).status.success());
    let old = snapshot(&out);
    assert!(old.contains_key("run.json") && old.contains_key("config.toml"));
    // The new set, and how long a run takes.
    let reference = dir.join("reference");
    let t = Instant::now();
    assert!(run(&reference, 2, 2).status.success());
    let span = t.elapsed().as_millis() as u64 + 50;
    let new = snapshot(&reference);
    assert!(
        !same_results(&old, &new),
        "seeds 1 and 2 gave identical results"
    );

    let mut state = 0x9e37_79b9_7f4a_7c15u64;
    let mut outcomes = BTreeMap::new();
    for round in 0..20 {
        // xorshift: reproducible moments, half over the whole run, half around its end
        // where the outputs are written and switched in.
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        let wait = if round % 4 < 2 {
            state % span
        } else {
            span * 6 / 10 + state % (span / 2)
        };
        let sigint = round % 2 == 1;
        // Every round starts from the earlier results.
        std::fs::remove_dir_all(&out).unwrap();
        std::fs::create_dir_all(&out).unwrap();
        for (name, bytes) in &old {
            std::fs::write(out.join(name), bytes).unwrap();
        }
        let mut child = run_cmd(&out, 2, 2).spawn().unwrap();
        let pid = child.id().to_string();
        std::thread::sleep(Duration::from_millis(wait));
        // Every other interrupting round sends SIGTERM, which cleans up the same way.
        let term = sigint && round % 4 == 3;
        if sigint {
            signal(&child, if term { "-TERM" } else { "-INT" });
        } else {
            child.kill().ok();
        }
        let status = child.wait().unwrap();
        let now = snapshot(&out);
        let which = if same_results(&now, &old) && now == old {
            "old"
        } else if same_results(&now, &new) {
            "new"
        } else {
            panic!(
                "round {round} ({} after {wait} ms): mixed folder {:?}",
                if sigint { "SIGINT" } else { "SIGKILL" },
                now.keys().collect::<Vec<_>>()
            );
        };
        *outcomes.entry(which).or_insert(0) += 1;
        if sigint {
            // Interrupted (130) or already done (0); never a partial success.
            // 130/143 from the handler, 0 if the run was already done, or death by the
            // signal itself if it came before `main` installed the handler.
            use std::os::unix::process::ExitStatusExt;
            let code = if term { 143 } else { 130 };
            let sig = if term { 15 } else { 2 };
            assert!(
                status.code() == Some(code)
                    || status.code() == Some(0)
                    || status.signal() == Some(sig),
                "interrupted run exit {status:?}"
            );
            // Its own staging folder is gone (a SIGKILLed run's may remain until the next
            // run into the folder gets that far).
            let own: Vec<String> = leftovers(&dir)
                .into_iter()
                .filter(|n| n.ends_with(&format!("-{pid}")))
                .collect();
            assert_eq!(own, Vec::<String>::new(), "SIGINT left files");
        }
    }
    // A file of the user's stops a later run and stays.
    std::fs::write(out.join("stale.txt"), "from another config").unwrap();
    assert_eq!(run(&out, 2, 2).status.code(), Some(2));
    assert!(out.join("stale.txt").is_file());
    std::fs::remove_file(out.join("stale.txt")).unwrap();
    // A later run removes what killed runs left behind and leaves only its own files.
    assert!(run(&out, 2, 2).status.success());
    assert!(same_results(&snapshot(&out), &new));
    assert_eq!(leftovers(&dir), Vec::<String>::new());
    eprintln!("outcomes: {outcomes:?}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_second_run_into_a_locked_folder_fails_at_once() {
    let dir = scratch("lock");
    let out = dir.join("out");
    let mut first = run_cmd(&out, 1, 100).spawn().unwrap();
    let lock = dir.join(".out.lock");
    let t = Instant::now();
    while !lock.exists() && t.elapsed() < Duration::from_secs(20) {
        std::thread::sleep(Duration::from_millis(5));
    }
    let second = run(&out, 2, 2);
    let first_status = first.wait().unwrap();
    let err = String::from_utf8_lossy(&second.stderr);
    assert_eq!(second.status.code(), Some(1), "{err}");
    assert!(
        err.contains("another run") && err.contains("--out"),
        "{err}"
    );
    assert!(first_status.success());
    assert!(!lock.exists());
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn exit_codes_and_nothing_written_on_bad_input() {
    let dir = scratch("codes");
    // Config error: 2, one line naming the key.
    let bad = dir.join("bad.toml");
    let text = std::fs::read_to_string(paper_config()).unwrap();
    std::fs::write(
        &bad,
        text.replace("kind = \"none\"", "kind = \"none\"\nbogus_key = 1"),
    )
    .unwrap();
    let out = dir.join("bad");
    let o = Command::new(BIN)
        .arg("run")
        .arg(&bad)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.starts_with("error: method[") && err.contains("bogus_key"),
        "{err}"
    );
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(!out.exists());
    // Usage error from clap: 2.
    let o = Command::new(BIN)
        .args(["run", "--trials", "x"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    // An --out under a regular file is found before any computing: 1, nothing written.
    let file = dir.join("file");
    std::fs::write(&file, "x").unwrap();
    let o = run(&file.join("out"), 1, 2);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("--out") && !err.contains("rows"), "{err}");
    // A folder that does not hold results is not replaced without --force.
    let mine = dir.join("mine");
    std::fs::create_dir_all(&mine).unwrap();
    std::fs::write(mine.join("notes.txt"), "keep").unwrap();
    let o = run(&mine, 1, 2);
    assert_eq!(o.status.code(), Some(2));
    assert_eq!(
        std::fs::read_to_string(mine.join("notes.txt")).unwrap(),
        "keep"
    );
    // With --force the results go beside it, and it stays.
    let o = run_cmd(&mine, 1, 2).arg("--force").output().unwrap();
    assert!(o.status.success());
    assert!(mine.join("notes.txt").exists() && mine.join("run.json").exists());
    // Sizes beyond the limits: 2, naming the key and the estimate.
    let o = run_cmd(&dir.join("big"), 1, 1_000_000_000)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.starts_with("error: trials: 1000000000") && err.contains("--max-"),
        "{err}"
    );
    assert!(!dir.join("big").exists());
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn provenance_is_recorded() {
    let dir = scratch("prov");
    let out = dir.join("out");
    assert!(run(&out, 7, 2).status.success());
    let run_json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("run.json")).unwrap()).unwrap();
    assert_eq!(run_json["seed"], 7);
    assert_eq!(run_json["trials"], 2);
    assert_eq!(run_json["version"], env!("CARGO_PKG_VERSION"));
    assert!(
        run_json["command"]
            .as_array()
            .unwrap()
            .iter()
            .any(|a| a == "--seed")
    );
    assert!(run_json["timings_s"]["simulate"].as_f64().unwrap() >= 0.0);
    // The resolved config reproduces the run, overrides included.
    let config = std::fs::read_to_string(out.join("config.toml")).unwrap();
    assert!(
        config.contains("seed = 7") && config.contains("trials = 2"),
        "{config}"
    );
    // --no-trajectories is recorded: the resolved config has no [trajectories] table (the
    // paper config has one), so re-running it without the flag does the same thing.
    assert!(!config.contains("[trajectories]"), "{config}");
    assert_eq!(run_json["no_trajectories"], true);
    let again = dir.join("again");
    let o = Command::new(BIN)
        .arg("run")
        .arg(out.join("config.toml"))
        .arg("--out")
        .arg(&again)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    // Everything but run.json (timings, command line) is the same run again.
    assert!(same_results(&snapshot(&out), &snapshot(&again)));
    std::fs::remove_dir_all(&dir).ok();
}

/// Labels that become file names, and sizes, are checked before anything is computed: exit
/// code 2, one line naming the key, nothing written (`run` and `stability`).
#[test]
fn labels_and_sizes_are_refused_before_computing() {
    let dir = scratch("labels");
    let config = |extra: &str, n: usize| {
        format!(
            "name = \"t\"\nseed = 1\ntrials = 2\nsteps = 20\ndt = 0.05\n[graph]\nkind = \"complete\"\nn = {n}\n[formation]\nkind = \"polygon\"\n[initial]\nlow = 0.0\nhigh = 1.0\n[metrics]\nv_at = 10\nsteady_window = [10, 19]\nauc_end = 10\nbootstrap = 10\n{extra}[[method]]\nkind = \"none\"\n"
        )
    };
    let refused = |cmd: &str, text: &str| {
        let cfg = dir.join("c.toml");
        std::fs::write(&cfg, text).unwrap();
        let out = dir.join("out");
        let mut c = Command::new(BIN);
        c.arg(cmd).arg(&cfg);
        if cmd == "run" {
            c.arg("--out").arg(&out);
        }
        let o = c.output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr).to_string();
        assert_eq!(o.status.code(), Some(2), "{err}");
        assert_eq!(err.lines().count(), 1, "{err}");
        assert!(!out.exists());
        err
    };
    let long = "s".repeat(300);
    let scenario = format!(
        "[detection]\ncalibration_trials = 2\n[[detection.scenario]]\nlabel = \"{long}\"\n"
    );
    let err = refused("run", &config(&scenario, 5));
    assert!(
        err.starts_with("error: detection.scenario[0].label: is 300 characters long"),
        "{err}"
    );
    let err = refused(
        "run",
        &config("", 5).replace("name = \"t\"", &format!("name = \"{long}\"")),
    );
    assert!(
        err.starts_with("error: name: is 300 characters long"),
        "{err}"
    );
    // A complete graph on 10^6 agents: refused by the estimate, for a run and the analysis.
    for cmd in ["run", "stability"] {
        let err = refused(cmd, &config("", 1_000_000));
        assert!(
            err.starts_with("error: graph.n: 1000000 needs an estimated") && err.contains("TB"),
            "{cmd}: {err}"
        );
    }
    // Small enough to simulate, too large for the dense stability analysis.
    let err = refused("stability", &config("", 1500).replace("complete", "cycle"));
    assert!(
        err.starts_with("error: graph.n: 1500 agents and 1500 links (dense dimension 3000)"),
        "{err}"
    );
    // A complete graph of 300 agents is small as a state (600) but its full-edge error
    // coordinates are 89,700-dimensional: refused with the key and the estimate, also as
    // one point of a stability sweep, instead of failing to allocate 64 GB.
    let err = refused("stability", &config("", 300));
    assert!(
        err.starts_with("error: graph.n: 300 agents and 44850 links (dense dimension 89700)"),
        "{err}"
    );
    let base = dir.join("base.toml");
    std::fs::write(
        &base,
        config(
            "[attack]\nagents = [0]\nkind = \"bias\"\nvector = [1.0, 1.0]\n",
            5,
        ),
    )
    .unwrap();
    let sweep = dir.join("sweep.toml");
    std::fs::write(
        &sweep,
        "base = \"base.toml\"\n[theory]\ngamma = 0.3\n[[axis]]\npath = \"graph\"\nvalues = [{ kind = \"complete\", n = 5 }, { kind = \"complete\", n = 300 }]\n",
    )
    .unwrap();
    let out = dir.join("sweep-out");
    let o = Command::new(BIN)
        .arg("sweep")
        .arg(&sweep)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("graph.n: 300 agents and 44850 links") && err.contains("GB"),
        "{err}"
    );
    assert!(!out.exists());
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn output_into_a_closed_pipe_ends_quietly() {
    use std::os::unix::process::ExitStatusExt;
    // A pipe whose reader is gone: the first write fails, as for `sosh … | head` once head
    // has exited.
    let (reader, writer) = std::io::pipe().unwrap();
    drop(reader);
    let out = Command::new(BIN)
        .args(["completions", "bash"])
        .stdout(writer)
        .stderr(Stdio::piped())
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.is_empty(), "{stderr}");
    assert_eq!(
        out.status.signal(),
        Some(13),
        "ended by SIGPIPE: {:?}",
        out.status
    );
}

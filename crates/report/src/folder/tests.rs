//! Tests of the output-folder contract: what sosh replaces, what it keeps, what it refuses.

use super::*;

/// A fresh scratch folder for one test.
fn scratch(tag: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("sosh-folder-{tag}-{}", std::process::id()));
    fs::remove_dir_all(&dir).ok();
    fs::create_dir_all(&dir).unwrap();
    dir
}

/// Writes one run of `files` into `dest` through the staging rule.
fn write_run(dest: &Path, force: bool, files: &[(&str, &str)]) -> anyhow::Result<Vec<PathBuf>> {
    let st = Staging::create(dest, force)?;
    for (name, text) in files {
        fs::write(st.path(name), text).unwrap();
    }
    st.commit()
}

fn names(dir: &Path) -> Vec<String> {
    let mut n: Vec<String> = fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    n.sort();
    n
}

fn is_usage(err: &anyhow::Error) -> bool {
    err.chain().any(|c| c.is::<UsageError>())
}

#[test]
fn staging_replaces_the_whole_folder_or_nothing() {
    let dir = scratch("swap");
    let dest = dir.join("out");
    write_run(
        &dest,
        false,
        &[("table.md", "old"), ("other.parquet", "old")],
    )
    .unwrap();
    // A dead run's staging folder is removed.
    fs::create_dir_all(dir.join(".out.staging-999999999")).unwrap();
    let st = Staging::new_for_test(&dest);
    assert!(!dir.join(".out.staging-999999999").exists());
    // Locked: a second writer fails at once.
    let err = Staging::create(&dest, false).err().unwrap().to_string();
    assert!(err.contains("another run"), "{err}");
    fs::write(st.path("table.md"), "new").unwrap();
    drop(st);
    assert_eq!(fs::read_to_string(dest.join("table.md")).unwrap(), "old");
    let written = write_run(&dest, false, &[("table.md", "new")]).unwrap();
    assert_eq!(written, [dest.join(MANIFEST_FILE), dest.join("table.md")]);
    assert_eq!(fs::read_to_string(dest.join("table.md")).unwrap(), "new");
    // sosh's own old file is gone with the old run.
    assert!(!dest.join("other.parquet").exists());
    assert_eq!(names(&dir), ["out"]);
    fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_user_file_beside_results_is_refused_and_kept_even_with_force() {
    let dir = scratch("user");
    let dest = dir.join("out");
    write_run(
        &dest,
        false,
        &[("table.md", "old"), ("curves.parquet", "old")],
    )
    .unwrap();
    fs::write(dest.join("notes.txt"), "mine").unwrap();
    fs::create_dir(dest.join("analysis")).unwrap();
    fs::write(dest.join("analysis/fig.py"), "mine").unwrap();
    let err = write_run(&dest, false, &[("table.md", "new")]).unwrap_err();
    assert!(is_usage(&err), "{err}");
    let msg = err.to_string();
    assert!(
        msg.contains("notes.txt") && msg.contains("analysis/"),
        "{msg}"
    );
    assert_eq!(fs::read_to_string(dest.join("table.md")).unwrap(), "old");
    // With --force the new results go beside them; sosh's old files are replaced.
    write_run(&dest, true, &[("table.md", "new")]).unwrap();
    assert_eq!(fs::read_to_string(dest.join("table.md")).unwrap(), "new");
    assert_eq!(fs::read_to_string(dest.join("notes.txt")).unwrap(), "mine");
    assert_eq!(
        fs::read_to_string(dest.join("analysis/fig.py")).unwrap(),
        "mine"
    );
    assert!(!dest.join("curves.parquet").exists());
    assert_eq!(
        names(&dest),
        ["analysis", "notes.txt", MANIFEST_FILE, "table.md"]
    );
    // The manifest lists only sosh's files: the next forced run still recognises them.
    write_run(&dest, true, &[("table.md", "newer")]).unwrap();
    assert_eq!(fs::read_to_string(dest.join("table.md")).unwrap(), "newer");
    assert_eq!(names(&dir), ["out"]);
    fs::remove_dir_all(&dir).ok();
}

#[test]
fn result_names_without_a_manifest_or_changed_files_are_the_users() {
    let dir = scratch("named");
    let dest = dir.join("out");
    fs::create_dir_all(&dest).unwrap();
    // Names alone no longer make a folder sosh's.
    fs::write(dest.join("run.json"), "{}").unwrap();
    fs::write(dest.join("thesis.tex"), "mine").unwrap();
    let err = write_run(&dest, false, &[("run.json", "new")]).unwrap_err();
    assert!(err.to_string().contains("thesis.tex"), "{err}");
    // Forcing may not overwrite a same-named file sosh did not write.
    let err = write_run(&dest, true, &[("run.json", "new")]).unwrap_err();
    assert!(
        err.to_string().contains("would overwrite run.json"),
        "{err}"
    );
    assert_eq!(fs::read_to_string(dest.join("run.json")).unwrap(), "{}");
    assert_eq!(fs::read_to_string(dest.join("thesis.tex")).unwrap(), "mine");
    // A listed file changed by hand is the user's too.
    let other = dir.join("other");
    write_run(&other, false, &[("table.md", "ours")]).unwrap();
    fs::write(other.join("table.md"), "edited").unwrap();
    let err = write_run(&other, false, &[("table.md", "new")]).unwrap_err();
    assert!(err.to_string().contains("table.md (changed"), "{err}");
    assert_eq!(
        fs::read_to_string(other.join("table.md")).unwrap(),
        "edited"
    );
    fs::remove_dir_all(&dir).ok();
}

#[test]
fn inputs_inside_the_output_are_refused_before_anything_is_written() {
    let dir = scratch("inputs");
    let dest = dir.join("out");
    fs::create_dir_all(dest.join("cfg")).unwrap();
    let config = dest.join("cfg/run.toml");
    fs::write(&config, "x").unwrap();
    for input in [config.as_path(), dest.join("cfg").as_path(), dest.as_path()] {
        let err = Staging::create_for(&dest, true, &[input]).err().unwrap();
        assert!(is_usage(&err), "{err}");
        assert!(err.to_string().contains("an input of this run"), "{err}");
    }
    // Through another spelling of the same folder too.
    let spelled = dir.join("out/../out");
    let err = Staging::create_for(&spelled, true, &[config.as_path()]).err();
    assert!(err.is_some());
    assert_eq!(fs::read_to_string(&config).unwrap(), "x");
    assert_eq!(names(&dir), ["out"]);
    fs::remove_dir_all(&dir).ok();
}

#[cfg(unix)]
#[test]
fn symlinks_as_output_or_lock_are_refused() {
    use std::os::unix::fs::symlink;
    let dir = scratch("links");
    let real = dir.join("real");
    fs::create_dir(&real).unwrap();
    symlink(&real, dir.join("link")).unwrap();
    symlink(dir.join("nowhere"), dir.join("dangling")).unwrap();
    for name in ["link", "dangling"] {
        let err = Staging::create(&dir.join(name), true).err().unwrap();
        assert!(is_usage(&err), "{err}");
        assert!(err.to_string().contains("symbolic link"), "{err}");
    }
    assert!(fs::symlink_metadata(dir.join("link")).unwrap().is_symlink());
    // A planted lock symlink: the file it points to is not touched.
    let victim = dir.join("victim.txt");
    fs::write(&victim, "precious").unwrap();
    symlink(&victim, dir.join(".out.lock")).unwrap();
    let err = Staging::create(&dir.join("out"), true).err().unwrap();
    assert!(err.to_string().contains("lock file"), "{err}");
    assert_eq!(fs::read_to_string(&victim).unwrap(), "precious");
    assert!(!dir.join("out").exists());
    fs::remove_dir_all(&dir).ok();
}

#[test]
fn bad_output_names_are_refused_before_anything_is_written() {
    let dir = scratch("names");
    let long = "x".repeat(300);
    for bad in [
        dir.join("o/."),
        dir.join("o/.."),
        dir.join(&long),
        PathBuf::from("/"),
    ] {
        let err = Staging::create(&bad, false).err().unwrap();
        assert!(is_usage(&err), "{}: {err}", bad.display());
        assert!(err.to_string().len() < 300, "{err}");
    }
    fs::write(dir.join("file"), "mine").unwrap();
    let err = Staging::create(&dir.join("file"), true).err().unwrap();
    assert!(err.to_string().contains("not a folder"), "{err}");
    assert_eq!(names(&dir), ["file"]);
    fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_staged_file_never_overwrites_its_input_or_a_foreign_file() {
    let dir = scratch("file");
    let header = "# thresholds written by sosh\n";
    let config = dir.join("config.toml");
    fs::write(&config, "name = \"x\"\n").unwrap();
    // Its own input, a foreign file, a folder.
    for (dest, want) in [
        (config.clone(), "input of this run"),
        (dir.clone(), "not a file"),
    ] {
        let err = StagedFile::create(&dest, header, &[config.as_path()])
            .err()
            .unwrap();
        assert!(is_usage(&err), "{err}");
        assert!(err.to_string().contains(want), "{err}");
    }
    let err = StagedFile::create(&config, header, &[]).err().unwrap();
    assert!(err.to_string().contains("not a file of this kind"), "{err}");
    assert_eq!(fs::read_to_string(&config).unwrap(), "name = \"x\"\n");
    // A new file, then the same kind replaced; nothing left beside it.
    let out = dir.join("t.toml");
    StagedFile::create(&out, header, &[config.as_path()])
        .unwrap()
        .commit(&format!("{header}a = 1\n"))
        .unwrap();
    StagedFile::create(&out, header, &[])
        .unwrap()
        .commit(&format!("{header}a = 2\n"))
        .unwrap();
    assert_eq!(
        fs::read_to_string(&out).unwrap(),
        format!("{header}a = 2\n")
    );
    // Dropped uncommitted: nothing written.
    drop(StagedFile::create(&dir.join("u.toml"), header, &[]).unwrap());
    assert_eq!(names(&dir), ["config.toml", "t.toml"]);
    fs::remove_dir_all(&dir).ok();
}

#[test]
fn messages_escape_and_shorten_names() {
    assert_eq!(shorten("a\nb"), "a\\nb");
    let long = shorten(&"é".repeat(500));
    assert!(
        long.chars().count() < 80 && long.ends_with("(500 chars)"),
        "{long}"
    );
}

impl Staging {
    fn new_for_test(dest: &Path) -> Self {
        Self::create(dest, false).unwrap()
    }
}

/// Random output folders (sosh's files, user files, edited files, sub-folders, symlinks, a
/// garbage or forged manifest) written into with and without `--force`, and interrupted
/// before the commit: no user file is ever lost or changed, and a successful commit leaves
/// exactly the new run plus the user's entries.
#[test]
fn fuzzed_folder_contents_never_lose_a_user_file() {
    use rand::{Rng, SeedableRng};
    let dir = scratch("fuzz");
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(16);
    let names = [
        "table.md",
        "run.json",
        "curves.parquet",
        "notes.txt",
        MANIFEST_FILE,
    ];
    let (mut ok, mut refused) = (0, 0);
    for case in 0..600 {
        let dest = dir.join(format!("out{case}"));
        if rng.random_bool(0.8) {
            let n = rng.random_range(0..4);
            let files: Vec<(&str, &str)> = names[..3].iter().take(n).map(|n| (*n, "old")).collect();
            write_run(&dest, false, &files).unwrap();
        } else {
            fs::create_dir_all(&dest).unwrap();
        }
        // The user's entries, with the bytes they must keep.
        let mut user: Vec<(PathBuf, Option<Vec<u8>>)> = Vec::new();
        for _ in 0..rng.random_range(0..4) {
            let name = names[rng.random_range(0..names.len())];
            let path = dest.join(name);
            match rng.random_range(0..4) {
                0 if !fs::symlink_metadata(&path).is_ok_and(|m| !m.is_file()) => {
                    let bytes = format!("user {case}").into_bytes();
                    fs::write(&path, &bytes).unwrap();
                    user.retain(|(p, _)| *p != path);
                    user.push((path, Some(bytes)));
                }
                1 if !path.exists() => {
                    fs::create_dir_all(path.join("inner")).unwrap();
                    fs::write(path.join("inner/x"), "deep").unwrap();
                    user.push((path.join("inner/x"), Some(b"deep".to_vec())));
                }
                #[cfg(unix)]
                2 if !path.exists() => {
                    std::os::unix::fs::symlink("/etc/hostname", &path).unwrap();
                    user.push((path, None));
                }
                _ => {
                    let junk = dest.join(format!("junk{}", rng.random_range(0..3)));
                    fs::write(&junk, "junk").unwrap();
                    user.retain(|(p, _)| *p != junk);
                    user.push((junk, Some(b"junk".to_vec())));
                }
            }
        }
        // A user's edit of the manifest may only make sosh recognise less, never more.
        let manifest_is_users = user.iter().any(|(p, _)| p.ends_with(MANIFEST_FILE));
        let force = rng.random_bool(0.5);
        let new: Vec<(&str, &str)> = names[..3]
            .iter()
            .filter(|_| rng.random_bool(0.6))
            .map(|n| (*n, "new"))
            .collect();
        let interrupt = rng.random_bool(0.2);
        let result = Staging::create(&dest, force).and_then(|st| {
            for (name, text) in &new {
                fs::write(st.path(name), text).unwrap();
            }
            if interrupt {
                drop(st);
                Ok(Vec::new())
            } else {
                st.commit()
            }
        });
        match &result {
            Ok(_) if !interrupt => ok += 1,
            Ok(_) => {}
            Err(_) => refused += 1,
        }
        for (path, bytes) in &user {
            if path.ends_with(MANIFEST_FILE) && result.is_ok() && !interrupt {
                continue; // a forged manifest is replaced by sosh's own (listed as a clash otherwise)
            }
            match bytes {
                Some(b) => assert_eq!(
                    fs::read(path).ok().as_ref(),
                    Some(b),
                    "case {case}: {} lost ({result:?})",
                    path.display()
                ),
                None => assert!(fs::symlink_metadata(path).is_ok_and(|m| m.is_symlink())),
            }
        }
        if let (Ok(_), false) = (&result, interrupt) {
            for (name, text) in &new {
                assert_eq!(fs::read_to_string(dest.join(name)).unwrap(), *text);
            }
            assert!(dest.join(MANIFEST_FILE).is_file() || manifest_is_users);
        }
        let stray: Vec<String> = names_of_dot_files(&dir);
        assert!(stray.is_empty(), "case {case}: left {stray:?}");
    }
    assert!(ok > 50 && refused > 50, "ok {ok}, refused {refused}");
    fs::remove_dir_all(&dir).ok();
}

fn names_of_dot_files(dir: &Path) -> Vec<String> {
    names(dir)
        .into_iter()
        .filter(|n| n.starts_with('.'))
        .collect()
}

//! `genscan demo`: the README's first command. Runs with no arguments but
//! an output folder, writes both reports, and can be run again into the
//! same folder; any other non-empty folder is refused.

use crate::util::{fails, ok};

#[test]
fn demo_runs_and_writes_both_reports() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("genscan-demo");
    let o = out.to_str().unwrap();
    let stdout = ok(&["demo", "--out", o]);
    for case in ["spoon-structured-light", "banana-shadow-sweep"] {
        let report = out.join(case).join("scan/report.html");
        assert!(
            report.is_file(),
            "{} missing; stdout:\n{stdout}",
            report.display()
        );
        assert!(
            stdout.contains(&report.display().to_string()),
            "the demo says where the report is:\n{stdout}"
        );
        assert!(out.join(case).join("scan/model.json").is_file());
    }
    assert!(
        stdout.contains("recognition tree") && stdout.contains("accuracy vs truth"),
        "{stdout}"
    );
    // The bowl runs only when asked for (`--case bowl`).
    assert!(!out.join("bowl-shadow-sweep").exists());
    // A second run replaces the earlier demo (rendering only, to keep the
    // test short: the replacement rule is the same).
    ok(&["demo", "--out", o, "--case", "spoon", "--render-only"]);
    assert!(!out.join("banana-shadow-sweep").exists());
    // A folder holding something else is refused.
    let other = d.path().join("mine");
    std::fs::create_dir(&other).unwrap();
    std::fs::write(other.join("thesis.tex"), "x").unwrap();
    let e = fails(&["demo", "--out", other.to_str().unwrap()]);
    assert!(e.contains("mine") && e.contains("--force"), "{e}");
    assert!(other.join("thesis.tex").is_file());
}

/// `genscan hierarchies | head -1`: a reader that stops early closes the
/// pipe; genscan ends quietly instead of panicking in `println!`.
#[test]
fn a_closed_stdout_ends_quietly() {
    use std::process::Stdio;
    for args in [&["hierarchies"][..], &["demo", "--help"][..]] {
        let mut child = crate::util::genscan()
            .args(args)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        // Close the read end before genscan writes (it is still starting).
        drop(child.stdout.take());
        let out = child.wait_with_output().unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(!stderr.contains("panicked"), "{args:?}: {stderr}");
        assert!(out.status.success(), "{args:?}: {:?} {stderr}", out.status);
    }
}

//! Sets build-time cfgs for tests that need something outside the project,
//! so they are compiled as `#[ignore = "..."]` when it is absent and show as
//! ignored, not as passed:
//! - `cfg(shared_data)` when the real captures of `../shared/data` (from this
//!   crate's folder) are present; `GENSCAN_REQUIRE_SHARED_DATA=1` (set by CI)
//!   makes their absence a build error instead.
//! - `cfg(chromium)` when a Chromium binary is installed (`GENSCAN_CHROMIUM`,
//!   else /usr/bin/chromium or chromium-browser), its path passed to the
//!   tests as the compile-time env `GENSCAN_CHROMIUM`;
//!   `GENSCAN_REQUIRE_CHROMIUM=1` (set by CI) makes its absence an error.
fn main() {
    shared_data();
    chromium();
}

fn shared_data() {
    println!("cargo::rustc-check-cfg=cfg(shared_data)");
    println!("cargo::rerun-if-env-changed=GENSCAN_REQUIRE_SHARED_DATA");
    let dir =
        std::path::Path::new(&std::env::var("CARGO_MANIFEST_DIR").unwrap()).join("../shared/data");
    println!("cargo::rerun-if-changed={}", dir.display());
    if dir.is_dir() {
        println!("cargo::rustc-cfg=shared_data");
    } else if std::env::var("GENSCAN_REQUIRE_SHARED_DATA").as_deref() == Ok("1") {
        panic!(
            "GENSCAN_REQUIRE_SHARED_DATA=1 but {} is absent",
            dir.display()
        );
    }
}

fn chromium() {
    println!("cargo::rustc-check-cfg=cfg(chromium)");
    println!("cargo::rerun-if-env-changed=GENSCAN_REQUIRE_CHROMIUM");
    println!("cargo::rerun-if-env-changed=GENSCAN_CHROMIUM");
    let given = std::env::var("GENSCAN_CHROMIUM").ok();
    let candidates: Vec<String> = match &given {
        Some(p) => vec![p.clone()],
        None => vec![
            "/usr/bin/chromium".into(),
            "/usr/bin/chromium-browser".into(),
        ],
    };
    if given.is_none() {
        // An install or removal changes the folder (a missing file would
        // rerun this script, and rebuild the crate, on every build).
        println!("cargo::rerun-if-changed=/usr/bin");
    }
    match candidates
        .iter()
        .find(|p| std::path::Path::new(p).is_file())
    {
        Some(p) => {
            println!("cargo::rustc-cfg=chromium");
            println!("cargo::rustc-env=GENSCAN_CHROMIUM={p}");
        }
        None if std::env::var("GENSCAN_REQUIRE_CHROMIUM").as_deref() == Ok("1") => {
            panic!("GENSCAN_REQUIRE_CHROMIUM=1 but no Chromium at {candidates:?}: apt-get install chromium")
        }
        None => {}
    }
}

//! The scan reports in a real browser: headless Chromium loads each demo
//! report (the spoon's four Gray-code views, the banana's four shadow
//! sweeps) from its file, offline. A screenshot shows the model drawn in
//! the 3-D canvas, the page logs no error, every recognition-tree node can
//! be scrolled to, the points can be coloured by view; and the page stays
//! under 4,000 px at 1400 px wide, the six-view turntable scan's included.
//!
//! The layout is read by a probe script added to a copy of the report
//! (measurements written into the DOM, read with `--dump-dom`), so the
//! report itself carries no test code. Chromium is found at build time
//! (build.rs sets `cfg(chromium)`); without it these tests show as ignored.

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// Window of every run: the width the report must read well at, tall
/// enough that the 3-D view is on the first screen.
const WINDOW: (u32, u32) = (1400, 1600);

/// The page height limit at [`WINDOW`]'s width.
const MAX_HEIGHT: f64 = 4000.0;

/// Catches errors from the start of the page (before the viewer runs).
const CATCH_ERRORS: &str = "<script>window.__errors=[];window.addEventListener('error',function(e){window.__errors.push(String(e.message));});</script>";

/// Measures the laid-out page, then switches the 3-D view's points to
/// their second colouring (by view; the viewer redraws at once on such a
/// choice) and checks that the canvas changed; writes the numbers into a
/// <pre id=probe>.
const PROBE: &str = r#"<script>
(function () {
  var out = { height: document.documentElement.scrollHeight, errors: window.__errors };
  var c = document.getElementById('view3d');
  if (c) { var r = c.getBoundingClientRect(); out.canvas = [r.left + scrollX, r.top + scrollY, r.width, r.height]; }
  var tree = document.querySelector('.tree');
  var nodes = tree ? tree.querySelectorAll('.node') : [];
  out.nodes = nodes.length;
  out.unreachable = [];
  if (tree) {
    var t = tree.getBoundingClientRect();
    nodes.forEach(function (n) {
      var b = n.getBoundingClientRect();
      var left = b.left - t.left + tree.scrollLeft;
      if (left < -0.5 || left + b.width > tree.scrollWidth + 0.5) out.unreachable.push(n.textContent.slice(0, 40));
    });
  }
  function signature() { return c ? c.toDataURL() : ''; }
  var before = signature();
  var radios = document.querySelectorAll('#layers3d input[type=radio]');
  out.colourings = radios.length;
  function finish() {
    out.recoloured = signature() !== before;
    out.legend = document.querySelectorAll('#layers3d .legend span').length;
    var pre = document.createElement('pre');
    pre.id = 'probe';
    pre.textContent = JSON.stringify(out);
    document.body.appendChild(pre);
  }
  if (radios.length > 1) radios[radios.length - 1].click();
  finish();
})();
</script>"#;

/// Runs headless Chromium on `page` with `extra` flags; returns stdout and
/// stderr (written to files: a DOM of megabytes would fill a pipe nobody
/// reads while waiting). Killed after a minute (a hung browser fails the
/// test).
fn chromium(page: &Path, extra: &[String]) -> (String, String) {
    let profile = tempfile::tempdir().unwrap();
    let (out_path, err_path) = (profile.path().join("stdout"), profile.path().join("stderr"));
    let Some(exe) = option_env!("GENSCAN_CHROMIUM") else {
        panic!("build.rs found no Chromium");
    };
    let mut child = Command::new(exe)
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--disable-quic",
            "--no-first-run",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--hide-scrollbars",
            "--enable-logging=stderr",
            "--virtual-time-budget=2000",
        ])
        .arg(format!(
            "--user-data-dir={}",
            profile.path().join("profile").display()
        ))
        .arg(format!("--window-size={},{}", WINDOW.0, WINDOW.1))
        .args(extra)
        .arg(format!("file://{}", page.display()))
        .stdin(Stdio::null())
        .stdout(std::fs::File::create(&out_path).unwrap())
        .stderr(std::fs::File::create(&err_path).unwrap())
        .spawn()
        .expect("chromium starts");
    let t0 = Instant::now();
    while child.try_wait().unwrap().is_none() {
        if t0.elapsed() > Duration::from_secs(60) {
            child.kill().ok();
            panic!("chromium did not finish on {} in 60 s", page.display());
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    (
        std::fs::read_to_string(&out_path).unwrap(),
        std::fs::read_to_string(&err_path).unwrap(),
    )
}

/// Console messages of the page (Chromium writes them to stderr with
/// --enable-logging, errors and uncaught exceptions included, without their
/// level): the report logs nothing, so any is a fault.
fn console_errors(stderr: &str) -> Vec<&str> {
    stderr.lines().filter(|l| l.contains(":CONSOLE")).collect()
}

/// What the probe measured.
fn probe(report: &Path, dir: &Path) -> serde_json::Value {
    let html = std::fs::read_to_string(report).unwrap();
    let html = html
        .replacen("<head>", &format!("<head>{CATCH_ERRORS}"), 1)
        .replacen("</body>", &format!("{PROBE}</body>"), 1);
    let page = dir.join("probe.html");
    std::fs::write(&page, html).unwrap();
    let (dom, stderr) = chromium(&page, &["--dump-dom".into()]);
    assert!(console_errors(&stderr).is_empty(), "console: {stderr}");
    let start = dom.find("<pre id=\"probe\">").expect("probe ran") + 16;
    let end = start + dom[start..].find("</pre>").unwrap();
    let text = dom[start..end]
        .replace("&quot;", "\"")
        .replace("&amp;", "&");
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{e}: {text}"))
}

/// Pixels of the screenshot inside `rect` (page pixels) that differ from
/// the canvas background, as a fraction of the rectangle.
fn drawn_fraction(png: &Path, rect: [f64; 4]) -> f64 {
    let img = image::open(png).unwrap().to_rgb8();
    let bg: [i32; 3] = [0xf3, 0xf5, 0xf8];
    let (x0, y0) = (rect[0].ceil() as u32 + 2, rect[1].ceil() as u32 + 2);
    let (x1, y1) = (
        ((rect[0] + rect[2]) as u32 - 2).min(img.width()),
        ((rect[1] + rect[3]) as u32 - 2).min(img.height()),
    );
    assert!(x1 > x0 && y1 > y0, "canvas {rect:?} outside the screenshot");
    let mut drawn = 0;
    for y in y0..y1 {
        for x in x0..x1 {
            let p = img.get_pixel(x, y).0;
            if (0..3).any(|k| (p[k] as i32 - bg[k]).abs() > 24) {
                drawn += 1;
            }
        }
    }
    drawn as f64 / ((x1 - x0) * (y1 - y0)) as f64
}

/// Checks the report in Chromium; returns its height (px) at [`WINDOW`]'s
/// width and what the probe measured.
fn check_in_browser(report: &Path) -> (f64, serde_json::Value) {
    let dir = tempfile::tempdir().unwrap();
    let p = probe(report, dir.path());
    let errors = p["errors"].as_array().unwrap();
    assert!(errors.is_empty(), "page errors: {errors:?}");
    assert!(p["nodes"].as_u64().unwrap() >= 4, "{p}");
    assert!(
        p["unreachable"].as_array().unwrap().is_empty(),
        "recognition-tree nodes outside the scrollable area: {p}"
    );
    let rect: Vec<f64> = p["canvas"]
        .as_array()
        .expect("the report has a 3-D canvas")
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    let shot = dir.path().join("shot.png");
    let (_, stderr) = chromium(report, &[format!("--screenshot={}", shot.display())]);
    assert!(console_errors(&stderr).is_empty(), "console: {stderr}");
    let f = drawn_fraction(&shot, [rect[0], rect[1], rect[2], rect[3]]);
    assert!(
        f > 0.03,
        "only {:.2} % of the 3-D canvas drawn after load",
        100.0 * f
    );
    (p["height"].as_f64().unwrap(), p)
}

/// Checks a report of `views` views in Chromium, its height included.
fn check_report(report: &Path, views: usize) {
    let (height, p) = check_in_browser(report);
    eprintln!(
        "{}: {height} px tall at {} px wide",
        report.display(),
        WINDOW.0
    );
    assert!(
        height <= MAX_HEIGHT,
        "the report is {height} px tall at {} px wide (≤ {MAX_HEIGHT} wanted)",
        WINDOW.0
    );
    // Several views: the points can be coloured by the view that measured
    // them, with one named swatch per view.
    if views > 1 {
        assert_eq!(p["colourings"], 2, "{p}");
        assert_eq!(
            p["recoloured"], true,
            "colouring by view changed nothing: {p}"
        );
        assert_eq!(p["legend"].as_u64(), Some(views as u64), "{p}");
    }
}

#[test]
#[cfg_attr(not(chromium), ignore = "needs Chromium (apt-get install chromium)")]
fn the_spoon_report_works_in_chromium() {
    let s = crate::scan::scanned("spoon-structured-light", "spoon");
    check_report(&s.out.join("report.html"), 4);
}

#[test]
#[cfg_attr(not(chromium), ignore = "needs Chromium (apt-get install chromium)")]
fn the_banana_report_works_in_chromium() {
    let s = crate::scan::scanned("banana-shadow-sweep", "banana");
    check_report(&s.out.join("report.html"), 4);
}

/// The six-view turntable scene (a box and a sphere) with the superquadric
/// hierarchy, whose recognition tree is the widest: at 320×240 its pictures
/// show at the report's thumbnail size as at any larger size.
#[test]
#[cfg_attr(not(chromium), ignore = "needs Chromium (apt-get install chromium)")]
fn the_six_view_turntable_report_works_in_chromium() {
    use crate::util::{ok, s, synth_turntable};
    let dir = tempfile::tempdir().unwrap();
    let (views, tt) = synth_turntable(&dir.path().join("syn"), "320x240");
    let out = dir.path().join("out");
    let calib = views[0].join("rig.calib.json");
    let mut a: Vec<&str> = vec!["scan"];
    a.extend(views.iter().map(|v| s(v)));
    a.extend([
        "--calib",
        s(&calib),
        "--hierarchy",
        "superquadric",
        "--poses",
        s(&tt),
        "--max-fit-points",
        "600",
        "-o",
        s(&out),
    ]);
    ok(&a);
    check_report(&out.join("report.html"), 6);
}

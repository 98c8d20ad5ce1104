//! A headless Chromium for the pages the demo writes (`replay.html`): the DOM a page
//! leaves behind after its scripts ran, and small readers of its tags.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// How long one Chromium run may take before it is killed.
pub const CHROMIUM_TIMEOUT: Duration = Duration::from_secs(90);

/// Chromium: `$CHROMIUM`, or `chromium` on the PATH. Fails (never skips) without it.
pub fn chromium() -> PathBuf {
    if let Some(p) = std::env::var_os("CHROMIUM") {
        return PathBuf::from(p);
    }
    let found = std::env::var_os("PATH").and_then(|paths| std::env::split_paths(&paths).map(|d| d.join("chromium")).find(|p| p.is_file()));
    found.unwrap_or_else(|| {
        panic!(
            "chromium is not installed, and the replay page's test needs it: install it with \
             `sudo apt-get install -y --no-install-recommends chromium` (Debian; .ci/run does this), \
             or point $CHROMIUM at a Chromium binary"
        )
    })
}

/// A fresh temporary folder for this test.
pub fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("replay-html-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("a temporary folder");
    d
}

/// The DOM of `page` opened at `fragment` (e.g. `#t=12.5`), after its scripts ran.
pub fn dump_dom(page: &Path, fragment: &str, work: &Path) -> String {
    let profile = work.join(format!("profile-{}", fragment.trim_start_matches('#').replace(['=', '.'], "_")));
    std::fs::create_dir_all(&profile).expect("a Chromium profile folder");
    let (out, err) = (work.join("dom.html"), work.join("chromium.err"));
    let mut child = Command::new(chromium())
        .args(["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run"])
        .args(["--disable-background-networking", "--disable-component-update", "--disable-sync"])
        .arg(format!("--user-data-dir={}", profile.display()))
        .arg("--virtual-time-budget=3000")
        .arg("--dump-dom")
        .arg(format!("file://{}{fragment}", page.display()))
        .stdin(Stdio::null())
        .stdout(std::fs::File::create(&out).expect("the DOM file"))
        .stderr(std::fs::File::create(&err).expect("chromium's log"))
        .spawn()
        .unwrap_or_else(|e| panic!("cannot start chromium ({e}); install it with `sudo apt-get install -y chromium`"));
    let until = Instant::now() + CHROMIUM_TIMEOUT;
    let status = loop {
        if let Some(s) = child.try_wait().expect("chromium's status") {
            break s;
        }
        if Instant::now() > until {
            let _ = child.kill();
            let _ = child.wait();
            panic!("chromium hung for {CHROMIUM_TIMEOUT:?} on {}: {}", page.display(), std::fs::read_to_string(&err).unwrap_or_default());
        }
        std::thread::sleep(Duration::from_millis(50));
    };
    let dom = std::fs::read_to_string(&out).expect("chromium's DOM dump");
    assert!(status.success() && dom.contains("</html>"), "chromium failed ({status}): {}", std::fs::read_to_string(&err).unwrap_or_default());
    let _ = std::fs::remove_dir_all(&profile);
    dom
}

/// The start tag of the element with `id`.
pub fn tag<'a>(dom: &'a str, id: &str) -> Option<&'a str> {
    let at = dom.find(&format!(" id=\"{id}\""))?;
    let start = dom[..at].rfind('<')?;
    let end = at + dom[at..].find('>')?;
    Some(&dom[start..=end])
}

/// The value of `name` in a start tag.
pub fn attr<'a>(tag: &'a str, name: &str) -> Option<&'a str> {
    let at = tag.find(&format!(" {name}=\""))? + name.len() + 3;
    Some(&tag[at..at + tag[at..].find('"')?])
}

/// The text inside the element with `id` (tags stripped; up to its first `</name>`).
pub fn text_of(dom: &str, id: &str, name: &str) -> String {
    let open = tag(dom, id).unwrap_or_else(|| panic!("no element #{id}"));
    let from = dom.find(open).expect("the tag is in the DOM") + open.len();
    let inner = &dom[from..from + dom[from..].find(&format!("</{name}>")).unwrap_or(0)];
    let mut text = String::new();
    let mut in_tag = false;
    for c in inner.chars() {
        match c {
            '<' => in_tag = true,
            '>' => in_tag = false,
            c if !in_tag => text.push(c),
            _ => {}
        }
    }
    text
}

/// A marker's position from its `translate(x y)`.
pub fn marker_at(dom: &str, id: &str) -> (f64, f64) {
    let t = tag(dom, id).unwrap_or_else(|| panic!("no marker #{id}"));
    let tr = attr(t, "transform").unwrap_or_else(|| panic!("#{id} has no transform: {t}"));
    let nums: Vec<f64> = tr.trim_start_matches("translate(").trim_end_matches(')').split([' ', ',']).filter(|s| !s.is_empty()).map(|s| s.parse().expect("a number")).collect();
    assert_eq!(nums.len(), 2, "{tr}");
    (nums[0], nums[1])
}

/// Fails with the page's own error report, if it wrote one.
pub fn assert_no_errors(dom: &str) {
    let errors = text_of(dom, "errors", "pre");
    assert!(errors.trim().is_empty(), "the page reported errors:\n{errors}");
    let body = dom.find("<body").map(|b| &dom[b..b + dom[b..].find('>').unwrap_or(0) + 1]).unwrap_or_default();
    assert_eq!(attr(body, "data-ready"), Some("yes"), "the page's script did not finish: {body}");
}


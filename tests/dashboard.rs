//! The dashboard in a real browser: headless Chromium driven over WebDriver (fantoccini,
//! Debian's chromium and chromium-driver) against a real `relnav server` and worker.
//!
//! Screenshots at 1280x800 and 390x844 land in `target/tmp/dashboard-screenshots/`.
//! Without the browser the tests skip with the reason, except under `CI=true`, where
//! that is a failure (`.ci/run` installs it).

mod support;

/// The synthetic finished sweeps `relnav bench table` times with (the binary's own fixture).
#[path = "../server/src/cli/fixture.rs"]
mod fixture;

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use fantoccini::wd::WebDriverCompatibleCommand;
use fantoccini::{Client, ClientBuilder};
use serde_json::{Value, json};
use support::{Server, Worker};

const TOKEN: &str = "dashboard-test-token";
const XSS_NAME: &str = "<img src=x onerror=alert(1)>";

/// One browser at a time: two Chromiums on two cores make both tests slow and flaky.
static SERIAL: tokio::sync::Mutex<()> = tokio::sync::Mutex::const_new(());

/// Chromium and ChromeDriver, or why the tests cannot run (a failure under CI=true).
fn browser_binaries() -> Option<(PathBuf, PathBuf)> {
    let find = |var: &str, default: &str| PathBuf::from(std::env::var(var).unwrap_or_else(|_| default.to_owned()));
    let chromium = find("RELNAV_CHROMIUM", "/usr/bin/chromium");
    let driver = find("RELNAV_CHROMEDRIVER", "/usr/bin/chromedriver");
    let missing: Vec<String> =
        [&chromium, &driver].iter().filter(|path| !path.exists()).map(|path| path.display().to_string()).collect();
    if missing.is_empty() {
        return Some((chromium, driver));
    }
    skip_or_fail(&format!("{} not found (Debian packages chromium and chromium-driver)", missing.join(" and ")));
    None
}

fn skip_or_fail(reason: &str) {
    if std::env::var("CI").as_deref() == Ok("true") {
        panic!("the browser tests cannot run under CI=true: {reason}");
    }
    eprintln!("skipping the browser test: {reason}");
}

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0").and_then(|listener| listener.local_addr()).expect("a free port").port()
}

/// ChromeDriver and one headless Chromium session.
struct Browser {
    client: Client,
    driver: Child,
    _profile: tempfile::TempDir,
}

/// ChromeDriver's log endpoint (`POST /session/{id}/se/log`), for the console's messages.
#[derive(Debug)]
struct BrowserLog;

impl WebDriverCompatibleCommand for BrowserLog {
    fn endpoint(&self, base: &url::Url, session: Option<&str>) -> Result<url::Url, url::ParseError> {
        base.join(&format!("session/{}/se/log", session.unwrap_or_default()))
    }

    fn method_and_body(&self, _: &url::Url) -> (http::Method, Option<String>) {
        (http::Method::POST, Some(json!({ "type": "browser" }).to_string()))
    }
}

impl Browser {
    /// Starts ChromeDriver and a session; `None` (skipped, or a failure under CI) when
    /// the browser cannot start.
    async fn start() -> Option<Self> {
        let (chromium, driver_path) = browser_binaries()?;
        let port = free_port();
        let mut driver = Command::new(&driver_path)
            .arg(format!("--port={port}"))
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .expect("chromedriver starts");
        let profile = tempfile::tempdir().expect("a profile folder");
        let capabilities = json!({
            "browserName": "chrome",
            "goog:loggingPrefs": { "browser": "ALL" },
            "goog:chromeOptions": {
                "binary": chromium,
                // As root, in a closed network: no sandbox, no background connections.
                "args": ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                    "--disable-background-networking", "--disable-component-update", "--disable-sync",
                    "--disable-dev-shm-usage", "--window-size=1280,800", "--js-flags=--expose-gc",
                    "--enable-precise-memory-info", format!("--user-data-dir={}", profile.path().display())],
            },
        });
        let capabilities = capabilities.as_object().expect("an object").clone();
        let webdriver = format!("http://127.0.0.1:{port}");
        let deadline = Instant::now() + Duration::from_secs(30);
        let client = loop {
            let connector = hyper_util::client::legacy::connect::HttpConnector::new();
            match ClientBuilder::new(connector).capabilities(capabilities.clone()).connect(&webdriver).await {
                Ok(client) => break client,
                Err(err) if Instant::now() < deadline => {
                    let _ = err;
                    tokio::time::sleep(Duration::from_millis(200)).await;
                }
                Err(err) => {
                    let _ = driver.kill();
                    let _ = driver.wait();
                    skip_or_fail(&format!("Chromium did not start through {}: {err}", driver_path.display()));
                    return None;
                }
            }
        };
        Some(Self { client, driver, _profile: profile })
    }

    async fn js(&self, script: &str) -> Value {
        self.client.execute(script, Vec::new()).await.unwrap_or_else(|err| panic!("`{script}` failed: {err}"))
    }

    /// Waits until `condition` (a JavaScript expression) is true.
    async fn until(&self, what: &str, condition: &str, timeout: Duration) {
        let deadline = Instant::now() + timeout;
        let script = format!("return Boolean({condition});");
        while self.js(&script).await != Value::Bool(true) {
            if deadline < Instant::now() {
                let body = self.js("return document.body.innerText.slice(0, 2000);").await;
                panic!("timed out waiting for {what} ({condition}); the page says: {body}");
            }
            tokio::time::sleep(Duration::from_millis(100)).await;
        }
    }

    /// Clicks the element `css` selects.
    async fn click(&self, css: &str) {
        let element =
            self.client.find(fantoccini::Locator::Css(css)).await.unwrap_or_else(|err| panic!("{css}: {err}"));
        element.click().await.unwrap_or_else(|err| panic!("clicking {css}: {err}"));
    }

    async fn open(&self, url: &str) {
        self.client.goto(url).await.unwrap_or_else(|err| panic!("opening {url}: {err}"));
    }

    /// The console's messages since the last call, as (level, message).
    async fn console(&self) -> Vec<(String, String)> {
        let entries = self.client.issue_cmd(BrowserLog).await.expect("the browser log");
        entries
            .as_array()
            .map(|entries| {
                entries
                    .iter()
                    .map(|entry| {
                        let text = |key: &str| entry[key].as_str().unwrap_or_default().to_owned();
                        (text("level"), text("message"))
                    })
                    .collect()
            })
            .unwrap_or_default()
    }

    /// Checks the console has no errors; with `expected_http`, a failed load the
    /// step provoked on purpose (4xx replies, a refused connection) is allowed.
    async fn assert_clean_console(&self, step: &str, expected_http: bool) {
        let errors: Vec<_> = self
            .console()
            .await
            .into_iter()
            .filter(|(level, _)| level == "SEVERE" || level == "WARNING")
            .filter(|(_, message)| {
                let provoked = message.contains("Failed to load resource")
                    && (message.contains("status of 4") || message.contains("ERR_CONNECTION_REFUSED"));
                !(expected_http && provoked)
            })
            .collect();
        assert!(errors.is_empty(), "console errors during {step}: {errors:?}");
    }

    async fn screenshot(&self, dir: &Path, name: &str) {
        let (width, height) = self.client.get_window_size().await.expect("the window size");
        let png = self.client.screenshot().await.expect("a screenshot");
        std::fs::write(dir.join(format!("{name}-{width}x{height}.png")), png).expect("writes the screenshot");
    }

    async fn quit(mut self) {
        let _ = self.client.close().await;
        let _ = self.driver.kill();
        let _ = self.driver.wait();
    }
}

fn screenshot_dir() -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("dashboard-screenshots");
    std::fs::create_dir_all(&dir).expect("the screenshot folder");
    dir
}

async fn post_sweep(rest: &str, body: &Value) -> (u16, Value) {
    let reply = reqwest::Client::new()
        .post(format!("{rest}/v1/sweeps"))
        .bearer_auth(TOKEN)
        .json(body)
        .send()
        .await
        .expect("POST /v1/sweeps");
    let status = reply.status().as_u16();
    (status, reply.json().await.expect("a JSON reply"))
}

async fn post_yaml(rest: &str, yaml: &str) -> (u16, Value) {
    let reply = reqwest::Client::new()
        .post(format!("{rest}/v1/sweeps"))
        .bearer_auth(TOKEN)
        .header("content-type", "application/yaml")
        .body(yaml.to_owned())
        .send()
        .await
        .expect("POST /v1/sweeps");
    let status = reply.status().as_u16();
    (status, reply.json().await.expect("a JSON reply"))
}

async fn get(rest: &str, path: &str) -> Value {
    let reply = reqwest::Client::new().get(format!("{rest}{path}")).bearer_auth(TOKEN).send().await.expect("GET");
    reply.json().await.expect("a JSON reply")
}

const DEMO_SWEEP: &str = "name: dash-demo
kind: test.sleep
base: {steps: 30, sleep_ms: 2400, noise: 0.1}
grid: {value: [1, 2]}
seeds: [0, 1]
";

/// Types `text` into the submit form's editor, replacing what it holds.
async fn fill_editor(browser: &Browser, text: &str) {
    let editor = browser.client.find(fantoccini::Locator::Id("sweep-yaml")).await.expect("the editor");
    editor.clear().await.expect("clears");
    // Set the value as the user's paste would, then fire `input` for the page's state.
    browser
        .client
        .execute(
            "const area = document.getElementById('sweep-yaml'); area.value = arguments[0]; \
             area.dispatchEvent(new Event('input', { bubbles: true }));",
            vec![json!(text)],
        )
        .await
        .expect("fills the editor");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_researcher_submits_a_sweep_and_watches_it_finish_in_the_browser() {
    let _serial = SERIAL.lock().await;
    let Some(browser) = Browser::start().await else { return };
    let shots = screenshot_dir();
    let dir = tempfile::tempdir().expect("a temporary folder");
    let db = dir.path().join("relnav.db");
    let server_flags = ["--token", TOKEN, "--heartbeat-secs", "1", "--lease-secs", "10"];
    let mut server = Server::start(&db, None, &server_flags);
    let rest = server.rest.clone();
    let _worker = Worker::start(&server.grpc, &["--token", TOKEN]);

    // A sweep whose name is markup, and an evaluation that stores a picture.
    let hostile = json!({ "name": XSS_NAME, "kind": "test.sleep", "base": { "steps": 1 }, "seeds": [0] });
    assert_eq!(post_sweep(&rest, &hostile).await.0, 201);
    let pictures = json!({ "name": "episode-pictures", "kind": "nav.eval",
        "base": { "policy": "orca", "episodes": 2, "render": { "episodes": [0], "pixels": 240 } }, "seeds": [0] });
    let (status, reply) = post_sweep(&rest, &pictures).await;
    assert_eq!(status, 201, "{reply}");
    let picture_run = reply["run_ids"][0].as_i64().expect("a run id");

    // 1. Without the token only the prompt is shown; the token opens the dashboard.
    browser.open(&format!("{rest}/?poll=250")).await;
    browser.until("the token prompt", "document.getElementById('login')", Duration::from_secs(20)).await;
    let text = browser.js("return document.body.innerText;").await;
    assert!(!text.as_str().unwrap_or_default().contains("episode-pictures"), "data shown without a token: {text}");
    browser.screenshot(&shots, "login").await;
    browser.assert_clean_console("the token prompt", false).await;
    let field = browser.client.find(fantoccini::Locator::Id("token")).await.expect("the token field");
    field.send_keys(TOKEN).await.expect("types the token");
    browser.click("#login button").await;
    browser.until("the sweeps table", "document.querySelector('#sweeps tbody tr')", Duration::from_secs(20)).await;

    // 2. The hostile name is text, not markup.
    browser
        .until(
            "the hostile sweep's name",
            &format!("document.getElementById('sweeps').innerText.includes({})", json!(XSS_NAME)),
            Duration::from_secs(10),
        )
        .await;
    let injected = browser.js("return document.querySelectorAll('img[src=\"x\"], img[onerror]').length;").await;
    assert_eq!(injected, json!(0), "the sweep's name became an element");
    browser.assert_clean_console("the sweeps page", false).await;

    // 3. A bad sweep shows the server's error against the field it names.
    let bad = DEMO_SWEEP.replace("noise: 0.1}", "noise: 0.1, bogus: 1}");
    let (status, refused) = post_yaml(&rest, &bad).await;
    assert_eq!(status, 422, "{refused}");
    let named = refused["field"].as_str().expect("the server names a field").to_owned();
    browser.open(&format!("{rest}/?poll=250#/submit")).await;
    browser.until("the submit form", "document.getElementById('sweep-yaml')", Duration::from_secs(10)).await;
    fill_editor(&browser, &bad).await;
    browser.click("#submit-form button[type=submit]").await;
    browser.until("the submission error", "document.getElementById('submit-error')", Duration::from_secs(10)).await;
    let shown = browser.js("return document.querySelector('#submit-error code.field').innerText;").await;
    assert_eq!(shown, json!(named));
    browser.screenshot(&shots, "submit-error").await;
    browser.assert_clean_console("a refused submission", true).await;

    // 4. A good one opens its sweep page, where its runs finish live.
    fill_editor(&browser, DEMO_SWEEP).await;
    browser.click("#submit-form button[type=submit]").await;
    browser
        .until(
            "the sweep page",
            "document.getElementById('sweep-name')?.innerText === 'dash-demo'",
            Duration::from_secs(10),
        )
        .await;
    browser
        .until("its runs", "document.querySelectorAll('#runs tbody tr').length === 4", Duration::from_secs(10))
        .await;
    browser.js("window.__notReloaded = true; return null;").await;
    let done_at_open = browser.js("return document.querySelectorAll('#runs .status-succeeded').length;").await;
    assert!(done_at_open.as_u64().expect("a count") < 4, "the runs ended before the page could show them live");
    browser
        .until(
            "every run succeeded",
            "document.querySelectorAll('#runs .status-succeeded').length === 4",
            Duration::from_secs(120),
        )
        .await;
    assert_eq!(browser.js("return window.__notReloaded === true;").await, json!(true), "the page reloaded");

    // 5. The result table: a row per value, mean ± std over the two seeds.
    browser
        .until(
            "the result table",
            "document.querySelectorAll('#results-table tbody tr').length === 2",
            Duration::from_secs(20),
        )
        .await;
    let table = browser.js("return document.getElementById('results-table').innerText;").await;
    assert!(table.as_str().expect("text").contains("(n=2)"), "{table}");
    assert!(table.as_str().expect("text").contains('±'), "{table}");
    // The runs' seed labels rows too: a row per value and seed, one run each.
    browser
        .js("[...document.querySelectorAll('.results .controls label')].find((l) => l.textContent.trim() === 'seed').querySelector('input').click(); return null;")
        .await;
    browser
        .until(
            "a row per seed",
            "document.querySelectorAll('#results-table tbody tr').length === 4",
            Duration::from_secs(20),
        )
        .await;
    let by_seed = browser.js("return document.getElementById('results-table').innerText;").await;
    assert!(by_seed.as_str().expect("text").contains("(n=1)"), "{by_seed}");
    browser.screenshot(&shots, "sweep").await;
    browser.assert_clean_console("the sweep page", false).await;

    // 6. A run's curve, with a second run of the sweep overlaid.
    let sweep_id = browser.js("return location.hash.split('/')[2];").await;
    let runs = get(&rest, &format!("/v1/runs?sweep={}", sweep_id.as_str().expect("an id"))).await;
    let run_id = runs["runs"][0]["id"].as_i64().expect("a run");
    browser.open(&format!("{rest}/?poll=250#/runs/{run_id}")).await;
    let curve = "document.querySelector('.chart[data-metric=\"loss\"] canvas')";
    browser.until("the loss curve", curve, Duration::from_secs(20)).await;
    browser.until("the overlay picker", "document.querySelector('.overlay input')", Duration::from_secs(10)).await;
    browser.js("document.querySelector('.overlay').open = true; document.querySelector('.overlay input').click(); return null;").await;
    browser
        .until(
            "two runs in the loss chart",
            "document.querySelector('.chart[data-metric=\"loss\"] .u-legend')?.innerText.match(/run \\d+/g)?.length === 2",
            Duration::from_secs(20),
        )
        .await;
    browser.screenshot(&shots, "run").await;
    browser.assert_clean_console("the run page", false).await;

    // 7. An image artifact is shown.
    support::eventually("the picture run to succeed", Duration::from_secs(120), || async {
        (get(&rest, &format!("/v1/runs/{picture_run}")).await["status"] == "succeeded").then_some(())
    })
    .await;
    browser.open(&format!("{rest}/?poll=250#/runs/{picture_run}")).await;
    let image = "document.querySelector('img[data-artifact=\"episode-0.png\"]')";
    browser
        .until(
            "the episode picture",
            &format!("{image}?.complete && {image}.naturalWidth > 0"),
            Duration::from_secs(20),
        )
        .await;
    browser.screenshot(&shots, "episode").await;
    browser.assert_clean_console("the picture's run page", false).await;

    // 8. Workers and models.
    browser.open(&format!("{rest}/?poll=250#/workers")).await;
    browser.until("the worker", "document.querySelector('#workers tbody tr')", Duration::from_secs(10)).await;
    browser.open(&format!("{rest}/?poll=250#/models")).await;
    browser
        .until(
            "the built-in model",
            "document.getElementById('models')?.innerText.includes('constant-velocity')",
            Duration::from_secs(10),
        )
        .await;
    browser.assert_clean_console("the workers and models pages", false).await;

    // 9. Missing things say so.
    for (hash, what) in [
        ("#/sweeps/999999", "Sweep 999999 not found"),
        ("#/runs/999999", "Run 999999 not found"),
        ("#/nowhere", "Page not found"),
    ] {
        browser.open(&format!("{rest}/?poll=250{hash}")).await;
        browser
            .until(what, &format!("document.body.innerText.includes({})", json!(what)), Duration::from_secs(10))
            .await;
    }
    browser.assert_clean_console("the missing pages", true).await;

    // 10. Phone-sized screenshots of the same pages.
    browser.client.set_window_size(390, 844).await.expect("resizes");
    for (name, hash, ready) in [
        ("sweeps", "#/sweeps".to_owned(), "document.querySelector('#sweeps tbody tr')"),
        (
            "sweep",
            format!("#/sweeps/{}", sweep_id.as_str().unwrap_or_default()),
            "document.querySelector('#results-table')",
        ),
        ("run", format!("#/runs/{run_id}"), curve),
        ("episode", format!("#/runs/{picture_run}"), "document.querySelector('img[data-artifact]')?.naturalWidth > 0"),
        ("workers", "#/workers".to_owned(), "document.querySelector('#workers tbody tr')"),
    ] {
        browser.open(&format!("{rest}/?poll=250{hash}")).await;
        browser.until(name, ready, Duration::from_secs(20)).await;
        // At phone width the page itself never scrolls sideways (wide tables scroll inside).
        let overflow = "const clipped = (e) => { for (let p = e.parentElement; p; p = p.parentElement) \
            { if (getComputedStyle(p).overflowX !== 'visible') return true; } return false; }; \
            return [document.documentElement.scrollWidth, innerWidth, [...document.querySelectorAll('body *')] \
            .filter((e) => e.getBoundingClientRect().right > innerWidth + 1 && !clipped(e)).slice(0, 5) \
            .map((e) => e.tagName + '.' + e.className)];";
        let widths = browser.js(overflow).await;
        assert!(widths[0].as_f64() <= widths[1].as_f64(), "the {name} page is wider than the phone: {widths}");
        browser.screenshot(&shots, name).await;
    }
    browser.client.set_window_size(1280, 800).await.expect("resizes");

    // 11. A page left open polls each of its views one call at a time, no more often
    // than its interval, and keeps its heap flat: 20 s of a finished run's page at
    // 100 ms polls (200 intervals).
    browser.open(&format!("{rest}/?poll=100#/runs/{run_id}")).await;
    browser.until("the loss curve", curve, Duration::from_secs(20)).await;
    tokio::time::sleep(Duration::from_secs(2)).await;
    let sample = "window.gc(); return [performance.memory.usedJSHeapSize, window.relnavStats.requests, \
        Object.fromEntries(Object.entries(window.relnavStats.byPath).map(([p, s]) => [p, s.requests]))];";
    let before = browser.js(sample).await;
    tokio::time::sleep(Duration::from_secs(20)).await;
    let after = browser.js(sample).await;
    let (heap_before, heap_after) = (before[0].as_f64().unwrap(), after[0].as_f64().unwrap());
    let requests = after[1].as_f64().unwrap() - before[1].as_f64().unwrap();
    let by_path = browser.js("return window.relnavStats.byPath;").await;
    println!(
        "dashboard: 20 s of a run page at 100 ms polls: {requests} requests, heap {:.0} -> {:.0} kB, per path {by_path}",
        heap_before / 1e3,
        heap_after / 1e3
    );
    assert!(10.0 <= requests, "the page stopped polling: {requests} requests in 20 s");
    for (path, counts) in by_path.as_object().expect("per-path counters") {
        let count = |sample: &Value| sample[2][path].as_f64().unwrap_or(0.0);
        let polled = count(&after) - count(&before);
        // One call per 100 ms interval at most (the interval runs after each reply).
        assert!(polled <= 201.0, "{path}: {polled} requests in 20 s at one poll per 100 ms");
        assert_eq!(counts["maxInFlight"], json!(1), "{path}: more than one call in flight at once");
    }
    assert!(heap_after - heap_before < 1e6, "the heap grew from {heap_before} to {heap_after} bytes");

    // 12. The server goes away: "disconnected", then back on the same address.
    browser.open(&format!("{rest}/?poll=250#/sweeps")).await;
    browser.until("the sweeps table", "document.querySelector('#sweeps tbody tr')", Duration::from_secs(10)).await;
    browser.assert_clean_console("the last pages", false).await;
    let ports = server.ports();
    server.kill();
    browser.until("the disconnected banner", "document.getElementById('disconnected')", Duration::from_secs(20)).await;
    browser.screenshot(&shots, "disconnected").await;
    let _server = Server::start(&db, Some(ports), &server_flags);
    browser
        .until(
            "the reconnection",
            "!document.getElementById('disconnected') && document.querySelector('#connection.online')",
            Duration::from_secs(30),
        )
        .await;
    browser.assert_clean_console("the disconnection", true).await;
    println!("dashboard: screenshots in {}", shots.display());
    browser.quit().await;
}

/// Milliseconds from navigation start to the performance mark `mark`, median of three
/// fresh loads of `url`.
async fn time_to_mark(browser: &Browser, url: &str, mark: &str) -> (f64, Value) {
    let mut times = Vec::new();
    let mut detail = Value::Null;
    for _ in 0..3 {
        browser.open("about:blank").await;
        browser.open(url).await;
        let entry = format!("performance.getEntriesByName({})[0]", json!(mark));
        browser.until(mark, &entry, Duration::from_secs(60)).await;
        let got = browser.js(&format!("const e = {entry}; return [e.startTime, e.detail];")).await;
        times.push(got[0].as_f64().expect("a time"));
        detail = got[1].clone();
    }
    times.sort_by(f64::total_cmp);
    (times[1], detail)
}

/// Two figures of the dashboard's speed, measured in the browser (printed, not asserted: a timing
/// is a benchmark's figure, not a test's verdict): a sweep of 2,500 runs with 1,000,000
/// metric points until its table is drawn, and a run of 100,000 points until its curves are.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_large_sweep_and_a_long_run_are_drawn_in_the_browser() {
    let _serial = SERIAL.lock().await;
    let Some(browser) = Browser::start().await else { return };
    let dir = tempfile::tempdir().expect("a temporary folder");
    let mut settings = support::settings();
    settings.max_runs_per_sweep = 10_000;
    settings.max_runs_per_request = 10_000;
    let queue = support::queue_at(dir.path(), settings).await;
    let grid = "name: large\nkind: test.sleep\ngrid: {value: [VALUES], steps: [STEPS]}\nseeds: [0]\n"
        .replace("VALUES", &(0..100).map(|v| v.to_string()).collect::<Vec<_>>().join(", "))
        .replace("STEPS", &(1..=25).map(|v| v.to_string()).collect::<Vec<_>>().join(", "));
    let large = queue.submit(&support::spec(&grid)).await.expect("submits");
    assert_eq!(large.run_ids.len(), 2_500);
    let long = queue
        .submit(&support::spec("name: long\nkind: test.sleep\nbase: {value: 1000}\nseeds: [0]\n"))
        .await
        .expect("submits");
    let pool = queue.db().pool();
    let setup = Instant::now();
    fixture::succeed_sweep(pool, large.sweep_id).await.expect("results");
    fixture::metric_points(pool, large.sweep_id, &["loss"], 400).await.expect("points");
    fixture::succeed_sweep(pool, long.sweep_id).await.expect("results");
    let names: Vec<String> = (0..10).map(|i| format!("metric_{i}")).collect();
    let names: Vec<&str> = names.iter().map(String::as_str).collect();
    fixture::metric_points(pool, long.sweep_id, &names, 10_000).await.expect("points");
    println!(
        "dashboard bench: 2,500 runs with 1,000,000 points and a run of 100,000 stored in {:.1} s",
        setup.elapsed().as_secs_f64()
    );
    drop(queue);
    let server = Server::start(&dir.path().join("relnav.db"), None, &[]);

    let sweep_url = format!("{}/#/sweeps/{}", server.rest, large.sweep_id);
    let (table_ms, table) = time_to_mark(&browser, &sweep_url, "relnav:table-drawn").await;
    assert_eq!(table["rows"], json!(2_500), "{table}");
    let rows = browser.js("return document.querySelectorAll('#results-table tbody tr').length;").await;
    assert_eq!(rows, json!(2_500));
    let run_url = format!("{}/#/runs/{}", server.rest, long.run_ids[0]);
    let (charts_ms, charts) = time_to_mark(&browser, &run_url, "relnav:charts-drawn").await;
    assert_eq!(charts["points"], json!(100_000), "{charts}");
    let drawn = browser.js("return document.querySelectorAll('.chart canvas').length;").await;
    assert_eq!(drawn, json!(10));
    browser.assert_clean_console("the large pages", false).await;
    println!(
        "dashboard bench: sweep page of 2,500 runs, table drawn {table_ms:.0} ms after navigation start (median of 3)"
    );
    println!(
        "dashboard bench: run page of 100,000 points, curves drawn {charts_ms:.0} ms after navigation start (median of 3)"
    );
    println!(
        "{}",
        json!({ "sweep_table_drawn_ms": table_ms, "run_curves_drawn_ms": charts_ms, "runs": 2_500,
        "sweep_metric_points": 1_000_000, "run_metric_points": 100_000 })
    );
    browser.quit().await;
}

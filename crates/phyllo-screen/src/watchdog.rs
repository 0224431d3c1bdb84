//! The watchdog (the dissertation's `workflow` and `watchdog` programs in one): re-queues the
//! jobs whose lease expired (their worker was killed, paused or cut off), moves jobs past
//! their rescue limit to DEAD, creates the capture-cycle statistics that a dead job would
//! otherwise hold up, and checks the backlog per job type, the nodes' heartbeats and the free
//! space of the data root against the platform settings. Warnings go to the `logging` table,
//! to stderr and, where configured, to a webhook (a JSON POST) and by e-mail (SMTP).

use std::io::{BufRead, BufReader, Write as _};
use std::net::TcpStream;
use std::time::Duration;

use crate::db::now_us;
use crate::error::Result;
use crate::platform::Platform;
use crate::queue::{self, NewJob};

/// What one round of the watchdog did.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize)]
pub struct Tick {
    /// Jobs re-queued after their lease expired.
    pub rescued: Vec<i64>,
    /// Jobs moved to DEAD.
    pub dead: Vec<i64>,
    /// Cycle statistics jobs created for cycles a dead job held up.
    pub statistics_jobs: usize,
    /// The warnings of this round (those also raised by the round before are logged and sent
    /// only once).
    pub warnings: Vec<String>,
}

/// One round.
pub fn tick(p: &Platform) -> Result<Tick> {
    let s = p.settings().clone();
    let (rescued, dead) = p.block_on(queue::rescue(p.db(), &s.retry()))?;
    for id in &rescued {
        p.log(
            "warn",
            "watchdog",
            Some(*id),
            &format!("job {id}: lease expired, re-queued"),
        )?;
    }
    for id in &dead {
        p.log(
            "error",
            "watchdog",
            Some(*id),
            &format!("job {id}: lease lost too often, dead"),
        )?;
    }
    p.block_on(p.db().exec(
        "UPDATE observation SET status = 'failed' WHERE status NOT IN ('measured', 'invalid', 'failed') \
         AND EXISTS (SELECT 1 FROM job j WHERE j.observation_id = observation.id AND j.state IN ('dead', 'cancelled'))",
        &[],
    ))?;
    let statistics_jobs = p.block_on(sweep_cycles(p))?;
    // Each warning has a key (what it is about); it is logged and sent when its key was not
    // raised by the round before, so that a lasting condition is reported once, not every round.
    let mut raised: Vec<(String, String)> = Vec::new();
    let backlog = p.block_on(p.db().rows(
        "SELECT job_type, COUNT(*) FROM job WHERE state IN ('new', 'error') GROUP BY job_type ORDER BY job_type",
        &[],
    ))?;
    for r in &backlog {
        if r.i(1) > s.backlog_warn {
            raised.push((
                format!("backlog:{}", r.s(0)),
                format!(
                    "backlog: {} jobs of type {} wait (more than {})",
                    r.i(1),
                    r.s(0),
                    s.backlog_warn
                ),
            ));
        }
    }
    let stale = now_us() - (s.heartbeat_warn_s * 1e6) as i64;
    let nodes = p.block_on(p.db().rows(
        "SELECT name, heartbeat_us FROM nodes WHERE state = 'running' AND heartbeat_us < $1 ORDER BY name",
        &[stale.into()],
    ))?;
    for r in &nodes {
        // A silent node is reported once and marked lost; it is 'running' again when it
        // registers anew.
        p.block_on(p.db().exec(
            "UPDATE nodes SET state = 'lost' WHERE name = $1 AND state = 'running'",
            &[r.s(0).into()],
        ))?;
        raised.push((
            format!("node:{}", r.s(0)),
            format!(
                "node {}: no heartbeat for {:.0} s (marked lost)",
                r.s(0),
                (now_us() - r.i(1)) as f64 / 1e6
            ),
        ));
    }
    if let Some(free) = p.store().free_bytes() {
        let mb = free as f64 / (1024.0 * 1024.0);
        if mb < s.min_free_mb {
            raised.push((
                "disk".into(),
                format!(
                    "data root {}: {mb:.0} MiB free (less than {:.0})",
                    p.store().describe(),
                    s.min_free_mb
                ),
            ));
        }
    }
    let before: Vec<String> = p
        .core("watchdog_warnings")?
        .and_then(|t| serde_json::from_str(&t).ok())
        .unwrap_or_default();
    let new: Vec<String> = raised
        .iter()
        .filter(|(k, _)| k.starts_with("node:") || !before.contains(k))
        .map(|(_, m)| m.clone())
        .collect();
    let keys: Vec<&String> = raised
        .iter()
        .map(|(k, _)| k)
        .filter(|k| !k.starts_with("node:"))
        .collect();
    p.block_on(crate::platform::set_core(
        p.db(),
        "watchdog_warnings",
        &serde_json::to_string(&keys).unwrap_or_default(),
    ))?;
    for w in &new {
        p.log("warn", "watchdog", None, w)?;
    }
    if !new.is_empty() {
        notify(p, &new);
    }
    let warnings = raised.into_iter().map(|(_, m)| m).collect();
    Ok(Tick {
        rescued,
        dead,
        statistics_jobs,
        warnings,
    })
}

/// Capture cycles whose every observation is finished or failed, without a statistics job:
/// one is created (a cycle whose last observation failed gets its statistics here).
async fn sweep_cycles(p: &Platform) -> Result<usize> {
    let rows = p
        .db()
        .rows(
            "SELECT o.campaign_id, o.time_h FROM observation o GROUP BY o.campaign_id, o.time_h \
             HAVING SUM(CASE WHEN o.status IN ('measured', 'invalid', 'failed') THEN 0 ELSE 1 END) = 0",
            &[],
        )
        .await?;
    let mut tx = p.db().begin().await?;
    let mut n = 0;
    for r in &rows {
        let (c, t) = (r.i(0), r.f(1));
        let hash = crate::campaign::by_id(p.db(), c).await?.profile_hash;
        let inserted = queue::insert(
            &mut tx,
            &NewJob {
                campaign_id: Some(c),
                observation_id: None,
                job_type: "statistics".into(),
                priority: 0,
                dedupe_key: Some(format!("statistics:{c}:{}", t.to_bits())),
                input: serde_json::json!({ "time_h": t }),
                config_hash: Some(hash),
                max_attempts: p.settings().max_attempts,
            },
        )
        .await?;
        n += usize::from(inserted.is_some());
    }
    tx.commit().await?;
    Ok(n)
}

/// Sends the warnings to the configured webhook and SMTP server; a failure to send is logged,
/// never fatal.
pub fn notify(p: &Platform, warnings: &[String]) {
    let s = p.settings();
    let text = warnings.join("\n");
    if let Some(url) = &s.notify_webhook {
        let body =
            serde_json::json!({ "source": "phyllo watchdog", "warnings": warnings }).to_string();
        if let Err(e) = post_json(url, &body) {
            let _ = p.log("error", "watchdog", None, &format!("webhook {url}: {e}"));
        }
    }
    if let (Some(server), Some(to)) = (&s.notify_smtp, &s.notify_to) {
        let from = s
            .notify_from
            .clone()
            .unwrap_or_else(|| "phyllo@localhost".into());
        if let Err(e) = send_mail(server, &from, to, "phyllo watchdog warning", &text) {
            let _ = p.log("error", "watchdog", None, &format!("SMTP {server}: {e}"));
        }
    }
}

/// POSTs a JSON body to an `http://host:port/path` URL (plain HTTP/1.1).
pub fn post_json(url: &str, body: &str) -> std::io::Result<u16> {
    let bad = |m: &str| std::io::Error::new(std::io::ErrorKind::InvalidInput, m.to_string());
    let rest = url
        .strip_prefix("http://")
        .ok_or_else(|| bad("only http:// URLs are supported"))?;
    let (host, path) = rest
        .split_once('/')
        .map_or((rest, "/".to_string()), |(h, p)| (h, format!("/{p}")));
    let mut stream = TcpStream::connect(host)?;
    stream.set_read_timeout(Some(Duration::from_secs(10)))?;
    write!(
        stream,
        "POST {path} HTTP/1.1\r\nHost: {host}\r\nContent-Type: application/json\r\nContent-Length: {}\r\nConnection: close\r\n\r\n{body}",
        body.len()
    )?;
    let mut line = String::new();
    BufReader::new(stream).read_line(&mut line)?;
    line.split_whitespace()
        .nth(1)
        .and_then(|c| c.parse().ok())
        .ok_or_else(|| bad("no HTTP status line in the answer"))
}

/// Sends one plain-text e-mail through an SMTP server at `host:port` (no authentication, no
/// TLS: a relay on the local network or the host itself).
pub fn send_mail(
    server: &str,
    from: &str,
    to: &str,
    subject: &str,
    text: &str,
) -> std::io::Result<()> {
    let stream = TcpStream::connect(server)?;
    stream.set_read_timeout(Some(Duration::from_secs(10)))?;
    let mut reader = BufReader::new(stream.try_clone()?);
    let mut w = stream;
    let expect = |reader: &mut BufReader<TcpStream>, code: &str| -> std::io::Result<()> {
        loop {
            let mut line = String::new();
            reader.read_line(&mut line)?;
            if line.len() < 4 {
                return Err(std::io::Error::other(format!(
                    "SMTP: short answer '{line}'"
                )));
            }
            if !line.starts_with(code) {
                return Err(std::io::Error::other(format!(
                    "SMTP: expected {code}, got '{}'",
                    line.trim()
                )));
            }
            // "250-..." continues, "250 ..." ends.
            if line.as_bytes()[3] == b' ' {
                return Ok(());
            }
        }
    };
    expect(&mut reader, "220")?;
    write!(w, "HELO phyllo\r\n")?;
    expect(&mut reader, "250")?;
    write!(w, "MAIL FROM:<{from}>\r\n")?;
    expect(&mut reader, "250")?;
    write!(w, "RCPT TO:<{to}>\r\n")?;
    expect(&mut reader, "250")?;
    write!(w, "DATA\r\n")?;
    expect(&mut reader, "354")?;
    let body: String = text
        .lines()
        .map(|l| {
            if l.starts_with('.') {
                format!(".{l}\r\n")
            } else {
                format!("{l}\r\n")
            }
        })
        .collect();
    write!(
        w,
        "From: {from}\r\nTo: {to}\r\nSubject: {subject}\r\nContent-Type: text/plain; charset=utf-8\r\n\r\n{body}.\r\n"
    )?;
    expect(&mut reader, "250")?;
    write!(w, "QUIT\r\n")?;
    Ok(())
}

/// Runs the watchdog every `interval` until `stop` is set.
pub fn run(p: &Platform, interval: Duration, stop: &std::sync::atomic::AtomicBool) -> Result<()> {
    use std::sync::atomic::Ordering;
    while !stop.load(Ordering::Relaxed) {
        match tick(p) {
            Ok(_) => {}
            Err(e) if e.is_transient() => tracing::warn!("watchdog: database unreachable: {e}"),
            Err(e) => return Err(e),
        }
        let until = std::time::Instant::now() + interval;
        while std::time::Instant::now() < until && !stop.load(Ordering::Relaxed) {
            std::thread::sleep(Duration::from_millis(50));
        }
    }
    Ok(())
}

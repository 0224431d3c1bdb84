//! Several "nodes" on one machine: each worker of a benchmark in a Linux network namespace of
//! its own (`ip netns`), joined to the host by a veth pair, reaching the PostgreSQL server over
//! that link through a small TCP relay on the host's end. A node then has its own loopback, its
//! own addresses and its own sockets, and every byte between it and the database crosses a
//! network interface, as between the dissertation's cluster nodes and its MASTER.
//!
//! Needs root (or CAP_NET_ADMIN) and iproute2's `ip`. Everything made is removed when the
//! [`Nodes`] value is dropped.

use std::io::{Read, Write};
use std::net::{Shutdown, SocketAddr, TcpListener, TcpStream, ToSocketAddrs};
use std::process::Command;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;

use crate::error::{Result, ScreenError};

/// One node: a namespace, its veth link and the relay on the host's end.
struct Node {
    name: String,
    host_end: SocketAddr,
    stop: Arc<AtomicBool>,
    relay: Option<JoinHandle<()>>,
}

/// The nodes of one benchmark run.
pub struct Nodes {
    nodes: Vec<Node>,
    /// The database URL as the nodes write it (the host's end of their link), per node.
    urls: Vec<String>,
}

fn ip(args: &[&str]) -> Result<()> {
    let out = Command::new("ip")
        .args(args)
        .output()
        .map_err(|e| ScreenError::io("run", "ip (iproute2)", e))?;
    if out.status.success() {
        Ok(())
    } else {
        Err(ScreenError::invalid(
            format!("`ip {}`", args.join(" ")),
            format!(
                "failed ({}): {} (network namespaces need root and iproute2)",
                out.status,
                String::from_utf8_lossy(&out.stderr).trim()
            ),
        ))
    }
}

/// Splits a PostgreSQL URL into the part before the host, the host and port, and the rest.
fn split_url(url: &str) -> Result<(&str, &str, &str)> {
    let bad = |why: &str| ScreenError::invalid(format!("database URL '{url}'"), why.to_string());
    let scheme_end = url.find("://").ok_or_else(|| bad("has no scheme"))? + 3;
    let rest = &url[scheme_end..];
    let authority_end = rest.find(['/', '?']).unwrap_or(rest.len());
    let authority = &rest[..authority_end];
    let host_start = authority.rfind('@').map_or(0, |i| i + 1);
    let host = &authority[host_start..];
    if host.is_empty() || host.starts_with('/') {
        return Err(bad(
            "names no TCP host (a node in a namespace reaches the server over TCP)",
        ));
    }
    Ok((
        &url[..scheme_end + host_start],
        host,
        &url[scheme_end + authority_end..],
    ))
}

/// Copies one direction of a relayed connection until either side closes.
fn pump(mut from: TcpStream, mut to: TcpStream) {
    let mut buf = vec![0u8; 64 * 1024];
    loop {
        match from.read(&mut buf) {
            Ok(0) | Err(_) => break,
            Ok(n) => {
                if to.write_all(&buf[..n]).is_err() {
                    break;
                }
            }
        }
    }
    let _ = to.shutdown(Shutdown::Write);
    let _ = from.shutdown(Shutdown::Read);
}

/// Accepts on `listener` and relays each connection to `upstream` until `stop` is set (and a
/// connection wakes the accept).
fn relay(listener: TcpListener, upstream: SocketAddr, stop: Arc<AtomicBool>) {
    for conn in listener.incoming() {
        if stop.load(Ordering::SeqCst) {
            break;
        }
        let Ok(client) = conn else { continue };
        let Ok(server) = TcpStream::connect(upstream) else {
            continue;
        };
        let _ = client.set_nodelay(true);
        let _ = server.set_nodelay(true);
        let (Ok(c2), Ok(s2)) = (client.try_clone(), server.try_clone()) else {
            continue;
        };
        std::thread::spawn(move || pump(client, server));
        std::thread::spawn(move || pump(s2, c2));
    }
}

impl Nodes {
    /// Creates `count` namespaces `phyllo-node-{tag}-{k}` with a veth link each
    /// (10.231.`k`.1 on the host, 10.231.`k`.2 in the node) and a relay from the host's end to
    /// the server of `url` (PostgreSQL).
    pub fn create(count: usize, tag: &str, url: &str) -> Result<Self> {
        if count > 250 {
            return Err(ScreenError::invalid("nodes", "at most 250"));
        }
        let (before, host, after) = split_url(url)?;
        let with_port = if host.contains(':') {
            host.to_string()
        } else {
            format!("{host}:5432")
        };
        let upstream = with_port
            .to_socket_addrs()
            .map_err(|e| ScreenError::io("resolve", &with_port, e))?
            .next()
            .ok_or_else(|| ScreenError::invalid(format!("host '{with_port}'"), "no address"))?;
        let mut made = Self {
            nodes: Vec::new(),
            urls: Vec::new(),
        };
        for k in 0..count {
            let name = format!("phyllo-node-{tag}-{k}");
            let (outer, inner) = (format!("phn{tag}{k}h"), format!("phn{tag}{k}n"));
            let (host_ip, node_ip) = (format!("10.231.{k}.1"), format!("10.231.{k}.2"));
            // A namespace left over from an interrupted run goes first (its veth with it).
            let _ = ip(&["netns", "del", &name]);
            ip(&["netns", "add", &name])?;
            // Registered before the rest, so that a failure below still removes it.
            made.nodes.push(Node {
                name: name.clone(),
                host_end: SocketAddr::new([0, 0, 0, 0].into(), 0),
                stop: Arc::new(AtomicBool::new(false)),
                relay: None,
            });
            ip(&[
                "link", "add", &outer, "type", "veth", "peer", "name", &inner,
            ])?;
            ip(&["link", "set", &inner, "netns", &name])?;
            ip(&["addr", "add", &format!("{host_ip}/30"), "dev", &outer])?;
            ip(&["link", "set", &outer, "up"])?;
            ip(&[
                "-n",
                &name,
                "addr",
                "add",
                &format!("{node_ip}/30"),
                "dev",
                &inner,
            ])?;
            ip(&["-n", &name, "link", "set", &inner, "up"])?;
            ip(&["-n", &name, "link", "set", "lo", "up"])?;
            let bind = format!("{host_ip}:{}", upstream.port());
            let listener =
                TcpListener::bind(&bind).map_err(|e| ScreenError::io("listen on", &bind, e))?;
            let node = made.nodes.last_mut().expect("pushed above");
            node.host_end = listener
                .local_addr()
                .map_err(|e| ScreenError::io("listen on", &bind, e))?;
            let stop = node.stop.clone();
            node.relay = Some(std::thread::spawn(move || relay(listener, upstream, stop)));
            made.urls.push(format!("{before}{bind}{after}"));
        }
        Ok(made)
    }

    /// The namespace of node `k`.
    pub fn namespace(&self, k: usize) -> &str {
        &self.nodes[k].name
    }

    /// The database URL for node `k`.
    pub fn url(&self, k: usize) -> &str {
        &self.urls[k]
    }
}

impl Drop for Nodes {
    fn drop(&mut self) {
        for node in &mut self.nodes {
            node.stop.store(true, Ordering::SeqCst);
            if let Some(relay) = node.relay.take() {
                // Wakes the accept, which then sees the stop.
                let _ = TcpStream::connect(node.host_end);
                let _ = relay.join();
            }
            let _ = ip(&["netns", "del", &node.name]);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::split_url;

    #[test]
    fn urls_split_around_the_host() {
        assert_eq!(
            split_url("postgres://postgres@127.0.0.1/smoke").expect("url"),
            ("postgres://postgres@", "127.0.0.1", "/smoke")
        );
        assert_eq!(
            split_url("postgresql://u:p@db.lab:6543/x?sslmode=disable").expect("url"),
            ("postgresql://u:p@", "db.lab:6543", "/x?sslmode=disable")
        );
        assert_eq!(
            split_url("postgres://localhost").expect("url"),
            ("postgres://", "localhost", "")
        );
        assert!(split_url("postgres:///db?host=/run/postgresql").is_err());
        assert!(split_url("no-scheme").is_err());
    }
}

//! A stage controller that speaks GRBL's G-code dialect over a serial port (GRBL 1.1 and
//! grblHAL: Arduino and 32-bit boards that drive stepper stages; the protocol is described in
//! GRBL's "Interface" documentation). The rig's `x`, `y` and `x2` axes are the controller's X,
//! Y and Z. A move is `G0` in absolute millimetres (`G21 G90`, sent once); it has arrived when
//! the real-time status report (`?`) says `Idle`. `error:N` and `ALARM:N` answers are errors
//! that name the command.

use std::fs::File;
use std::io::{Read, Write};
use std::time::{Duration, Instant};

use super::devices::{Stage, StagePosition};
use crate::error::{Result, ScreenError};

/// How long a command may wait for its `ok`.
const ANSWER: Duration = Duration::from_secs(10);
/// How long a move or homing may take.
const ARRIVE: Duration = Duration::from_secs(300);

/// A GRBL controller on a serial port.
pub struct Grbl {
    port: File,
    name: String,
    pending: Vec<u8>,
}

impl Grbl {
    /// Opens `path` (`/dev/ttyUSB0`, `/dev/ttyACM0`) at `baud` in raw mode, wakes the
    /// controller and sets millimetres and absolute coordinates.
    pub fn open(path: &str, baud: u32) -> Result<Self> {
        let port = std::fs::OpenOptions::new()
            .read(true)
            .write(true)
            .open(path)
            .map_err(|e| ScreenError::io("open", path, e))?;
        let bad = |e: rustix::io::Errno| {
            ScreenError::invalid(
                format!("serial port {path}"),
                format!("cannot set it to raw mode at {baud} baud: {e}"),
            )
        };
        let mut t = rustix::termios::tcgetattr(&port).map_err(bad)?;
        t.make_raw();
        t.set_speed(baud).map_err(bad)?;
        // Reads return after 0.1 s without data.
        t.special_codes[rustix::termios::SpecialCodeIndex::VMIN] = 0;
        t.special_codes[rustix::termios::SpecialCodeIndex::VTIME] = 1;
        rustix::termios::tcsetattr(&port, rustix::termios::OptionalActions::Now, &t)
            .map_err(bad)?;
        let mut g = Self {
            port,
            name: format!("grbl on {path}"),
            pending: Vec::new(),
        };
        g.write(b"\r\n\r\n")?;
        // The greeting, when the board has just reset; none when it was running.
        let until = Instant::now() + Duration::from_millis(1500);
        while Instant::now() < until {
            match g.line(until)? {
                Some(l) if l.starts_with("Grbl") || l.starts_with("GrblHAL") => break,
                _ => {}
            }
        }
        g.command("G21 G90")?;
        Ok(g)
    }

    fn write(&mut self, bytes: &[u8]) -> Result<()> {
        self.port
            .write_all(bytes)
            .and_then(|()| self.port.flush())
            .map_err(|e| ScreenError::invalid(self.name.clone(), format!("cannot write: {e}")))
    }

    /// The next line, or `None` when `until` passes first.
    fn line(&mut self, until: Instant) -> Result<Option<String>> {
        loop {
            if let Some(k) = self.pending.iter().position(|&b| b == b'\n') {
                let raw: Vec<u8> = self.pending.drain(..=k).collect();
                let text = String::from_utf8_lossy(&raw).trim().to_string();
                if text.is_empty() {
                    continue;
                }
                return Ok(Some(text));
            }
            if Instant::now() >= until {
                return Ok(None);
            }
            let mut buf = [0u8; 256];
            match self.port.read(&mut buf) {
                Ok(0) => {}
                Ok(n) => self.pending.extend_from_slice(&buf[..n]),
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                Err(e) => {
                    return Err(ScreenError::invalid(
                        self.name.clone(),
                        format!("cannot read: {e}"),
                    ));
                }
            }
        }
    }

    /// Sends one line and waits for its `ok`.
    pub fn command(&mut self, cmd: &str) -> Result<()> {
        self.write(format!("{cmd}\n").as_bytes())?;
        let until = Instant::now() + ANSWER;
        loop {
            match self.line(until)? {
                Some(l) if l == "ok" => return Ok(()),
                Some(l) if l.starts_with("error:") || l.starts_with("ALARM:") => {
                    return Err(ScreenError::invalid(
                        self.name.clone(),
                        format!("`{cmd}` was answered {l}"),
                    ));
                }
                Some(_) => {}
                None => {
                    return Err(ScreenError::invalid(
                        self.name.clone(),
                        format!("no answer to `{cmd}` within {} s", ANSWER.as_secs()),
                    ));
                }
            }
        }
    }

    /// The status report: the state (`Idle`, `Run`, `Alarm`, …) and the machine position.
    pub fn status(&mut self) -> Result<(String, [f64; 3])> {
        self.write(b"?")?;
        let until = Instant::now() + ANSWER;
        loop {
            match self.line(until)? {
                Some(l) if l.starts_with('<') => return parse_status(&l, &self.name),
                Some(_) => {}
                None => {
                    return Err(ScreenError::invalid(
                        self.name.clone(),
                        "no status report within 10 s",
                    ));
                }
            }
        }
    }

    fn wait_idle(&mut self, what: &str) -> Result<[f64; 3]> {
        let until = Instant::now() + ARRIVE;
        loop {
            let (state, pos) = self.status()?;
            match state.as_str() {
                "Idle" => return Ok(pos),
                s if s.starts_with("Alarm") || s.starts_with("Door") => {
                    return Err(ScreenError::invalid(
                        self.name.clone(),
                        format!("{what}: the controller reports {s}"),
                    ));
                }
                _ => {}
            }
            if Instant::now() >= until {
                return Err(ScreenError::invalid(
                    self.name.clone(),
                    format!("{what}: not arrived within {} s", ARRIVE.as_secs()),
                ));
            }
            std::thread::sleep(Duration::from_millis(20));
        }
    }
}

/// Parses `<Idle|MPos:1.000,2.000,0.000|FS:0,0>` (GRBL 1.1) or `<Idle,MPos:…,WPos:…>` (0.9).
fn parse_status(line: &str, name: &str) -> Result<(String, [f64; 3])> {
    let inner = line.trim_start_matches('<').trim_end_matches('>');
    let mut fields = inner.split(['|', ',']);
    let state = fields.next().unwrap_or_default().to_string();
    let rest: Vec<&str> = inner.split('|').collect();
    let mpos = rest
        .iter()
        .find_map(|f| f.strip_prefix("MPos:"))
        .or_else(|| inner.split("MPos:").nth(1))
        .ok_or_else(|| {
            ScreenError::invalid(name.to_string(), format!("status `{line}` has no MPos"))
        })?;
    let v: Vec<f64> = mpos
        .split(',')
        .take(3)
        .map(|s| s.trim().parse::<f64>())
        .collect::<std::result::Result<_, _>>()
        .map_err(|_| {
            ScreenError::invalid(
                name.to_string(),
                format!("status `{line}`: MPos is not three numbers"),
            )
        })?;
    if v.len() < 3 {
        return Err(ScreenError::invalid(
            name.to_string(),
            format!("status `{line}`: MPos is not three numbers"),
        ));
    }
    Ok((state, [v[0], v[1], v[2]]))
}

impl Stage for Grbl {
    fn name(&self) -> String {
        self.name.clone()
    }

    fn move_to(&mut self, t: StagePosition) -> Result<()> {
        self.command(&format!("G0 X{:.4} Y{:.4} Z{:.4}", t.x_mm, t.y_mm, t.x2_mm))?;
        self.wait_idle("move")?;
        Ok(())
    }

    fn position(&mut self) -> Result<StagePosition> {
        let (_, p) = self.status()?;
        Ok(StagePosition {
            x_mm: p[0],
            y_mm: p[1],
            x2_mm: p[2],
        })
    }

    fn home(&mut self) -> Result<()> {
        self.command("$H")?;
        self.wait_idle("homing")?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::os::fd::OwnedFd;

    /// A GRBL controller on the master side of a pseudo-terminal (until the slave closes, or
    /// `stop_after` commands): it greets, answers `ok`, reports
    /// `Run` for a few status polls after each move and then `Idle` at the target, rejects
    /// moves beyond 100 mm with `error:15` (travel exceeded), as GRBL does with soft limits.
    fn controller(master: OwnedFd, stop_after: usize) -> std::thread::JoinHandle<Vec<String>> {
        std::thread::spawn(move || {
            let file = File::from(master);
            let mut out = file.try_clone().expect("clone the master");
            let mut reader = std::io::BufReader::new(file);
            let mut greeted = false;
            let mut pos = [0.0f64; 3];
            let mut busy = 0;
            let mut seen = Vec::new();
            let mut line = Vec::new();
            let mut byte = [0u8; 1];
            while seen.len() < stop_after {
                if reader.read(&mut byte).unwrap_or(0) == 0 {
                    break;
                }
                if byte[0] == b'?' {
                    let state = if busy > 0 { "Run" } else { "Idle" };
                    busy = (busy - 1).max(0);
                    let _ = write!(
                        out,
                        "<{state}|MPos:{:.3},{:.3},{:.3}|FS:0,0>\r\n",
                        pos[0], pos[1], pos[2]
                    );
                    continue;
                }
                if byte[0] != b'\n' {
                    line.push(byte[0]);
                    continue;
                }
                let cmd = String::from_utf8_lossy(&line).trim().to_string();
                line.clear();
                if cmd.is_empty() {
                    // The wake-up: answer with the greeting of a board that has just reset.
                    if !greeted {
                        greeted = true;
                        let _ = out.write_all(b"\r\nGrbl 1.1h ['$' for help]\r\n");
                    }
                    continue;
                }
                seen.push(cmd.clone());
                if let Some(args) = cmd.strip_prefix("G0 ") {
                    let mut target = pos;
                    for a in args.split_whitespace() {
                        let v: f64 = a[1..].parse().unwrap_or(0.0);
                        match &a[..1] {
                            "X" => target[0] = v,
                            "Y" => target[1] = v,
                            "Z" => target[2] = v,
                            _ => {}
                        }
                    }
                    if target.iter().any(|v| *v > 100.0) {
                        let _ = out.write_all(b"error:15\r\n");
                        continue;
                    }
                    pos = target;
                    busy = 3;
                } else if cmd == "$H" {
                    pos = [0.0; 3];
                }
                let _ = out.write_all(b"ok\r\n");
            }
            seen
        })
    }

    fn pty() -> (OwnedFd, String) {
        use rustix::pty::{OpenptFlags, grantpt, openpt, ptsname, unlockpt};
        let master = openpt(OpenptFlags::RDWR | OpenptFlags::NOCTTY).expect("openpt");
        grantpt(&master).expect("grantpt");
        unlockpt(&master).expect("unlockpt");
        let name = ptsname(&master, Vec::new()).expect("ptsname");
        (master, name.to_string_lossy().to_string())
    }

    /// Moves arrive where they were sent (after the controller has reported `Run`), homing
    /// returns to zero, and a rejected move is an error that names the command and the code.
    #[test]
    fn grbl_on_a_pseudo_terminal() {
        let (master, slave) = pty();
        let ctl = controller(master, 100);
        let mut g = Grbl::open(&slave, 115_200).expect("open the stage");
        let target = StagePosition {
            x_mm: 12.5,
            y_mm: 40.25,
            x2_mm: 20.0,
        };
        g.move_to(target).expect("move");
        assert_eq!(g.position().expect("position"), target);
        let e = g
            .move_to(StagePosition {
                x_mm: 250.0,
                ..target
            })
            .expect_err("beyond the soft limit");
        let msg = e.to_string();
        assert!(
            msg.contains("error:15") && msg.contains("G0 X250.0000"),
            "{msg}"
        );
        g.home().expect("home");
        assert_eq!(g.position().expect("position"), StagePosition::default());
        drop(g);
        let seen = ctl.join().expect("controller");
        assert_eq!(seen[0], "G21 G90");
        assert_eq!(seen[1], "G0 X12.5000 Y40.2500 Z20.0000");
    }

    #[test]
    fn status_lines() {
        let (s, p) = parse_status("<Idle|MPos:1.000,2.500,-3.000|FS:0,0>", "t").expect("1.1");
        assert_eq!((s.as_str(), p), ("Idle", [1.0, 2.5, -3.0]));
        let (s, p) = parse_status("<Run,MPos:4.000,5.000,6.000,WPos:0,0,0>", "t").expect("0.9");
        assert_eq!((s.as_str(), p), ("Run", [4.0, 5.0, 6.0]));
        assert!(parse_status("<Idle|FS:0,0>", "t").is_err());
    }
}

//! Client of the dashboard server (port 29999): one command line, one reply line.

use std::io::{BufRead, BufReader, Write};
use std::net::{SocketAddr, TcpStream, ToSocketAddrs};
use std::time::Duration;

use crate::error::RobotError;

/// A dashboard connection.
#[derive(Debug)]
pub struct Dashboard {
    reader: BufReader<TcpStream>,
    writer: TcpStream,
    addr: SocketAddr,
}

fn link(addr: impl std::fmt::Display, what: &str, e: impl std::fmt::Display) -> RobotError {
    RobotError::Link(format!("dashboard {addr}: {what}: {e}"))
}

impl Dashboard {
    /// Connect and read the banner (2.5 s for each, as ur_rtde allows).
    pub fn connect(host: &str, port: u16) -> Result<Dashboard, RobotError> {
        let addr = (host, port)
            .to_socket_addrs()
            .map_err(|e| link(format!("{host}:{port}"), "bad address", e))?
            .next()
            .ok_or_else(|| link(format!("{host}:{port}"), "bad address", "no address"))?;
        let timeout = Duration::from_millis(2500);
        let stream = TcpStream::connect_timeout(&addr, timeout)
            .map_err(|e| link(addr, "cannot connect (is the controller on?)", e))?;
        stream
            .set_read_timeout(Some(timeout))
            .map_err(|e| link(addr, "socket", e))?;
        // One command, one reply: without this, Nagle's algorithm holds a command's tail
        // until the server's delayed ACK (~40 ms a round trip).
        stream
            .set_nodelay(true)
            .map_err(|e| link(addr, "socket", e))?;
        let writer = stream.try_clone().map_err(|e| link(addr, "socket", e))?;
        let mut d = Dashboard {
            reader: BufReader::new(stream),
            writer,
            addr,
        };
        let banner = d.read_line()?;
        if !banner.starts_with("Connected: Universal Robots Dashboard Server") {
            return Err(link(addr, "unexpected banner", banner));
        }
        Ok(d)
    }

    fn read_line(&mut self) -> Result<String, RobotError> {
        let mut line = String::new();
        match self.reader.read_line(&mut line) {
            Ok(0) => Err(link(self.addr, "read", "connection closed")),
            Ok(_) => Ok(line.trim_end().to_string()),
            Err(e) => Err(link(self.addr, "no reply within 2.5 s", e)),
        }
    }

    /// Send one command, return the reply line.
    pub fn command(&mut self, line: &str) -> Result<String, RobotError> {
        // One write per command line.
        self.writer
            .write_all(format!("{line}\n").as_bytes())
            .map_err(|e| link(self.addr, "write", e))?;
        self.read_line()
    }

    /// `robotmode`, e.g. `RUNNING`.
    pub fn robot_mode(&mut self) -> Result<String, RobotError> {
        let r = self.command("robotmode")?;
        Ok(r.trim_start_matches("Robotmode: ").to_string())
    }

    /// `safetystatus`, e.g. `NORMAL`.
    pub fn safety_status(&mut self) -> Result<String, RobotError> {
        let r = self.command("safetystatus")?;
        Ok(r.trim_start_matches("Safetystatus: ").to_string())
    }

    /// Power on, release the brakes, and wait (up to `timeout`) for RUNNING.
    pub fn power_up(&mut self, timeout: Duration) -> Result<(), RobotError> {
        let start = std::time::Instant::now();
        loop {
            match self.robot_mode()?.as_str() {
                "RUNNING" => return Ok(()),
                "POWER_OFF" => {
                    self.command("power on")?;
                }
                "IDLE" => {
                    self.command("brake release")?;
                }
                _ => {}
            }
            if start.elapsed() > timeout {
                return Err(link(
                    self.addr,
                    "power up",
                    format!("robot not RUNNING after {} s", timeout.as_secs_f64()),
                ));
            }
            std::thread::sleep(Duration::from_millis(50));
        }
    }

    /// `stop` the running program.
    pub fn stop(&mut self) -> Result<(), RobotError> {
        match self.command("stop")?.as_str() {
            "Stopped" => Ok(()),
            other => Err(link(self.addr, "stop", other)),
        }
    }

    /// `unlock protective stop`.
    pub fn unlock_protective_stop(&mut self) -> Result<(), RobotError> {
        match self.command("unlock protective stop")?.as_str() {
            "Protective stop releasing" => Ok(()),
            other => Err(link(self.addr, "unlock protective stop", other)),
        }
    }
}

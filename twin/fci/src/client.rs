//! A minimal FCI client over std sockets, speaking either version: what the benchmark and the
//! protocol tests drive the server with, and the start of a bridge to a real arm (which is a
//! client of the robot's FCI).

use std::io::{Read, Write};
use std::net::{SocketAddr, TcpStream, UdpSocket};
use std::time::Duration;

use crate::service::Response;
use crate::{
    Command, CommandHeader, Request, RobotCommand, RobotState, Status, Version, HEADER_SIZE,
};

/// Why a client call failed.
#[derive(Debug, thiserror::Error)]
pub enum ClientError {
    #[error("{0}")]
    Io(#[from] std::io::Error),
    #[error("{0}")]
    Decode(#[from] crate::DecodeError),
    #[error("the robot speaks robot server version {server}; this client asked for {asked}")]
    Incompatible { server: u16, asked: u16 },
}

/// A connected client.
pub struct FciClient {
    version: Version,
    tcp: TcpStream,
    udp: UdpSocket,
    robot: Option<SocketAddr>,
    next_id: u32,
    buf: [u8; 4096],
    /// Where a newer state lands while the socket is drained.
    spare: [u8; 4096],
}

impl FciClient {
    /// Connects to `address` (port 1337) as a `version` client, with `timeout` on every read.
    pub fn connect(
        address: SocketAddr,
        version: Version,
        timeout: Duration,
    ) -> Result<Self, ClientError> {
        Self::connect_as(address, version, version.number(), timeout)
    }

    /// Like [`FciClient::connect`], announcing `announce` as the library's version (to try a
    /// version the server does not speak).
    pub fn connect_as(
        address: SocketAddr,
        version: Version,
        announce: u16,
        timeout: Duration,
    ) -> Result<Self, ClientError> {
        let tcp = TcpStream::connect_timeout(&address, timeout)?;
        tcp.set_nodelay(true)?;
        tcp.set_read_timeout(Some(timeout))?;
        let local = tcp.local_addr()?.ip();
        let udp = UdpSocket::bind(SocketAddr::new(local, 0))?;
        udp.set_read_timeout(Some(timeout))?;
        let mut c = FciClient {
            version,
            tcp,
            udp,
            robot: None,
            next_id: 0,
            buf: [0; 4096],
            spare: [0; 4096],
        };
        let port = c.udp.local_addr()?.port();
        let id = c.send(&Request::Connect {
            version: announce,
            udp_port: port,
        })?;
        let reply = c.receive()?;
        let h = CommandHeader::decode(&reply)?;
        let status = reply.get(HEADER_SIZE).copied().unwrap_or(u8::MAX);
        let server = u16::from_le_bytes([
            reply.get(HEADER_SIZE + 1).copied().unwrap_or(0),
            reply.get(HEADER_SIZE + 2).copied().unwrap_or(0),
        ]);
        if h.command_id != id || status != 0 {
            return Err(ClientError::Incompatible {
                server,
                asked: announce,
            });
        }
        Ok(c)
    }

    fn send(&mut self, r: &Request) -> Result<u32, ClientError> {
        let id = self.next_id;
        self.next_id += 1;
        self.tcp.write_all(&r.encode(self.version, id)?)?;
        Ok(id)
    }

    fn receive(&mut self) -> Result<Vec<u8>, ClientError> {
        let mut h = [0u8; HEADER_SIZE];
        self.tcp.read_exact(&mut h)?;
        let header = CommandHeader::decode(&h)?;
        let mut m = h.to_vec();
        m.resize(header.size as usize, 0);
        self.tcp.read_exact(&mut m[HEADER_SIZE..])?;
        Ok(m)
    }

    /// Sends `r` and waits for its response's status (and body).
    pub fn request(&mut self, r: &Request) -> Result<(Status, Vec<u8>), ClientError> {
        let command = r.command();
        self.send(r)?;
        let m = self.receive()?;
        let resp = Response::decode(self.version, command, &m)?;
        Ok((resp.status, resp.body.to_vec()))
    }

    /// Waits for the second response of a `Move` (its end).
    pub fn move_end(&mut self) -> Result<Status, ClientError> {
        let m = self.receive()?;
        Ok(Response::decode(self.version, Command::Move, &m)?.status)
    }

    /// The next state datagram.
    pub fn read_state(&mut self) -> Result<RobotState, ClientError> {
        let (n, from) = self.udp.recv_from(&mut self.buf)?;
        self.robot = Some(from);
        Ok(RobotState::decode(self.version, &self.buf[..n])?)
    }

    /// The newest state datagram: waits for one, then takes any that queued behind it (a
    /// client answers the robot's newest state, as libfranka does).
    pub fn read_newest_state(&mut self) -> Result<RobotState, ClientError> {
        // a signal (Ctrl-C, Ctrl-\) interrupts the wait: wait again
        let (mut n, from) = loop {
            match self.udp.recv_from(&mut self.buf) {
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
                r => break r?,
            }
        };
        self.robot = Some(from);
        self.udp.set_nonblocking(true)?;
        loop {
            match self.udp.recv_from(&mut self.spare) {
                Ok((m, _)) => {
                    self.buf[..m].copy_from_slice(&self.spare[..m]);
                    n = m;
                }
                Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => break,
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
                Err(e) => {
                    self.udp.set_nonblocking(false)?;
                    return Err(e.into());
                }
            }
        }
        self.udp.set_nonblocking(false)?;
        Ok(RobotState::decode(self.version, &self.buf[..n])?)
    }

    /// A response that has arrived on the command connection (a `Move`'s end, a request's
    /// answer), without waiting for one: `None` when none is there yet.
    pub fn poll_response(&mut self) -> Result<Option<(CommandHeader, Vec<u8>)>, ClientError> {
        let mut h = [0u8; HEADER_SIZE];
        self.tcp.set_nonblocking(true)?;
        let peeked = self.tcp.peek(&mut h);
        self.tcp.set_nonblocking(false)?;
        match peeked {
            Ok(n) if n == HEADER_SIZE => {
                let m = self.receive()?;
                Ok(Some((CommandHeader::decode(&m)?, m)))
            }
            Ok(0) => Err(std::io::Error::new(
                std::io::ErrorKind::ConnectionAborted,
                "the robot closed the command connection",
            )
            .into()),
            Ok(_) => Ok(None),
            Err(e)
                if matches!(
                    e.kind(),
                    std::io::ErrorKind::WouldBlock | std::io::ErrorKind::Interrupted
                ) =>
            {
                Ok(None)
            }
            Err(e) => Err(e.into()),
        }
    }

    /// How long [`FciClient::read_state`] waits for a state.
    pub fn set_state_timeout(&mut self, timeout: Duration) -> Result<(), ClientError> {
        Ok(self.udp.set_read_timeout(Some(timeout))?)
    }

    /// The robot server version spoken.
    pub fn version(&self) -> Version {
        self.version
    }

    /// Sends a command to where the states come from.
    pub fn send_command(&mut self, c: &RobotCommand) -> Result<(), ClientError> {
        let Some(to) = self.robot else {
            return Err(std::io::Error::other("no state received yet").into());
        };
        let mut out = [0u8; 512];
        let n = c.encode(self.version, &mut out);
        self.udp.send_to(&out[..n], to)?;
        Ok(())
    }
}

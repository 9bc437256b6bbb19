//! The FCI server's sockets: a thread accepting libfranka's TCP command connection (one
//! client at a time, as a robot takes one), a thread receiving its UDP commands, and the
//! calls the twin's cycle makes ([`FciServer::begin_cycle`], [`FciServer::send_state`],
//! [`FciServer::await_command`] ...). Everything the client asks is decided by the pure
//! [`FciSession`] on the cycle's own thread.

use std::collections::VecDeque;
use std::io::{Read, Write};
use std::net::{IpAddr, Shutdown, SocketAddr, TcpListener, TcpStream, UdpSocket};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Condvar, Mutex, PoisonError};

use crate::lock;
use std::time::{Duration, Instant};

use franka_fci::service::connect_response;
use franka_fci::{
    CommandHeader, Request, RobotCommand, RobotState, Status, Version, COMMAND_PORT, HEADER_SIZE,
};
use serde::{Deserialize, Serialize};
use twin_model::Vector7;

use crate::faults::{Direction, LinkFaults};
use crate::session::{FciSession, Handled};
use twin_sim::robot::TickEvent;
use twin_sim::Twin;

/// What the FCI server saw over a run.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct FciStats {
    /// Where it listened (`HOST:1337`).
    pub address: String,
    /// Clients that connected (and were accepted).
    pub connections: u64,
    /// Clients refused: a version neither 5 nor 10, or a second client while one was connected.
    pub refused_connections: u64,
    /// Motions started.
    pub motions: u64,
    /// Commands applied.
    pub commands: u64,
    /// Cycles of a moving motion without their command.
    pub lost_cycles: u64,
    /// Motions ended by a reflex.
    pub reflexes: u64,
    /// Zenoh commands refused while an FCI motion had the robot.
    pub zenoh_commands_refused: u64,
    /// Datagrams or requests that did not decode.
    pub invalid: u64,
    /// State sent to its command received (us), over the commands applied.
    #[serde(default)]
    pub round_trip_us: twin_world::Percentiles,
}

/// Send times of the recent states, by message id.
const SENT_RING: usize = 64;

struct Client {
    generation: u64,
    version: Version,
    udp_peer: SocketAddr,
    writer: TcpStream,
}

#[derive(Default)]
struct Inbox {
    client: Option<Client>,
    generation: u64,
    requests: VecDeque<(u64, u32, Request)>,
    command: Option<(u64, RobotCommand, Instant)>,
    /// The id of the newest command applied.
    applied: u64,
    refused: u64,
    invalid: u64,
    notes: Vec<String>,
}

type Shared = Arc<(Mutex<Inbox>, Condvar)>;

/// The FCI server of one twin.
pub struct FciServer {
    shared: Shared,
    udp: UdpSocket,
    address: SocketAddr,
    stop: Arc<AtomicBool>,
    threads: Vec<std::thread::JoinHandle<()>>,
    /// The current client's session and its connection's generation.
    session: Option<(u64, FciSession, TcpStream, SocketAddr)>,
    notes: Vec<String>,
    /// The model library version 5 clients load, read as the server binds.
    library: crate::model_library::Preloaded,
    buf: [u8; RobotState::size(Version::V5)],
    totals: FciStats,
    quiet: bool,
    faults: LinkFaults,
    sent: [(u64, Instant); SENT_RING],
    round_trips: std::cell::RefCell<twin_world::Histogram>,
}

impl FciServer {
    /// Listens on `host`, port 1337 (libfranka's command port; the UDP socket's port is
    /// ephemeral, as a robot's).
    pub fn bind(host: IpAddr) -> std::io::Result<Self> {
        Self::bind_to(SocketAddr::new(host, COMMAND_PORT))
    }

    /// Listens on `address` (a port other than 1337 serves clients other than libfranka).
    pub fn bind_to(address: SocketAddr) -> std::io::Result<Self> {
        let listener = TcpListener::bind(address)?;
        listener.set_nonblocking(true)?;
        let udp = UdpSocket::bind(SocketAddr::new(address.ip(), 0))?;
        udp.set_read_timeout(Some(Duration::from_millis(50)))?;
        let shared: Shared = Arc::new((Mutex::new(Inbox::default()), Condvar::new()));
        let stop = Arc::new(AtomicBool::new(false));
        let accept = {
            let (shared, stop) = (shared.clone(), stop.clone());
            std::thread::Builder::new()
                .name("fci-accept".into())
                .spawn(move || accept_loop(listener, shared, stop))?
        };
        let receive = {
            let (shared, stop, udp) = (shared.clone(), stop.clone(), udp.try_clone()?);
            std::thread::Builder::new()
                .name("fci-udp".into())
                .spawn(move || receive_loop(udp, shared, stop))?
        };
        Ok(FciServer {
            shared,
            udp,
            address,
            stop,
            threads: vec![accept, receive],
            session: None,
            notes: Vec::new(),
            buf: [0; RobotState::size(Version::V5)],
            totals: FciStats {
                address: address.to_string(),
                ..FciStats::default()
            },
            quiet: false,
            faults: LinkFaults::default(),
            sent: [(0, Instant::now()); SENT_RING],
            round_trips: std::cell::RefCell::new(twin_world::Histogram::new()),
            library: crate::model_library::preload(),
        })
    }

    /// Faults to inject on the link (see [`LinkFaults`]; real time).
    pub fn with_faults(mut self, faults: LinkFaults) -> Self {
        self.faults = faults;
        self
    }

    /// No log lines on standard error.
    pub fn quiet(mut self, quiet: bool) -> Self {
        self.quiet = quiet;
        self
    }

    pub fn address(&self) -> SocketAddr {
        self.address
    }

    /// Whether the running FCI motion has had a command yet.
    pub fn motion_commanded(&self) -> bool {
        self.session
            .as_ref()
            .and_then(|(_, s, _, _)| s.motion())
            .is_some_and(|m| m.commands > 0)
    }

    /// Whether an FCI motion has the robot.
    pub fn motion_active(&self) -> bool {
        self.session
            .as_ref()
            .is_some_and(|(_, s, _, _)| s.motion().is_some())
    }

    fn log(&mut self, line: String) {
        if !self.quiet {
            eprintln!("twin fci: {line}");
        }
        self.notes.push(line);
    }

    /// Lines logged so far (what was refused and why).
    pub fn notes(&self) -> &[String] {
        &self.notes
    }

    /// Cycle start: follows a client that came or went, and answers its requests.
    /// `zenoh_driven`: a zenoh controller has the robot (an FCI `Move` is then refused).
    pub fn begin_cycle(&mut self, twin: &mut Twin, zenoh_driven: bool) {
        let current = self.session.as_ref().map(|(gen, ..)| *gen);
        let (client, requests, notes) = {
            let mut g = lock(&self.shared.0);
            // the stream is cloned only for a new connection, not on every cycle
            let client = g.client.as_ref().map(|c| {
                let writer = (Some(c.generation) != current).then(|| c.writer.try_clone());
                (c.generation, c.version, c.udp_peer, writer)
            });
            let requests: Vec<_> = g.requests.drain(..).collect();
            (client, requests, std::mem::take(&mut g.notes))
        };
        for n in notes {
            self.log(n);
        }
        match (&self.session, client) {
            (Some((gen, ..)), Some((g, ..))) if *gen == g => {}
            (_, Some((g, version, peer, Some(Ok(writer))))) => {
                self.retire();
                self.totals.connections += 1;
                self.log(format!("client {peer} connected ({version})"));
                let session = FciSession::new(version, self.library.clone());
                self.session = Some((g, session, writer, peer));
            }
            (_, Some((_, _, _, Some(Err(e))))) => {
                self.log(format!("client connection unusable: {e}"))
            }
            // unreachable: a stream is cloned whenever the generation is not the session's
            (_, Some((_, _, _, None))) => {}
            (Some(_), None) => {
                self.retire();
                self.log("client disconnected".into());
            }
            (None, None) => {}
        }
        let Some((gen, _, _, _)) = &self.session else {
            return;
        };
        let gen = *gen;
        let mut notes = Vec::new();
        let mut out = Vec::new();
        if let Some((_, session, _, _)) = &mut self.session {
            for (_, id, request) in requests.iter().filter(|(g, ..)| *g == gen) {
                if let Handled::Reply(b) =
                    session.handle(*id, request, twin, zenoh_driven, &mut notes)
                {
                    out.extend_from_slice(&b);
                }
            }
            if let Some(b) = session.poll_recovery(twin) {
                out.extend_from_slice(&b);
            }
        }
        for n in notes {
            self.log(n);
        }
        self.write(&out);
    }

    fn write(&mut self, bytes: &[u8]) {
        if bytes.is_empty() {
            return;
        }
        if let Some((_, _, w, _)) = &mut self.session {
            if let Err(e) = w.write_all(bytes) {
                let line = format!("could not answer the client: {e}");
                let _ = w.shutdown(Shutdown::Both);
                self.log(line);
            }
        }
    }

    /// Folds the session's totals in and drops it.
    fn retire(&mut self) {
        if let Some((_, s, w, _)) = self.session.take() {
            self.totals.motions += s.motions;
            self.totals.commands += s.commands;
            self.totals.lost_cycles += s.lost;
            self.totals.reflexes += s.reflexes;
            let _ = w.shutdown(Shutdown::Both);
        }
    }

    /// Sends the state of the current cycle (id `message_id`, increasing) to the client.
    pub fn send_state(&mut self, twin: &Twin, message_id: u64) {
        let Some((_, session, _, peer)) = &self.session else {
            return;
        };
        if self.faults.stalled(message_id) || self.faults.lost(message_id, Direction::State) {
            return;
        }
        let state = session.state(twin, message_id);
        let n = state.encode(session.version(), &mut self.buf);
        // a full socket buffer or an unreachable port is a lost datagram, as on a network
        let _ = self.udp.send_to(&self.buf[..n], peer);
        self.sent[(message_id as usize) % SENT_RING] = (message_id, Instant::now());
    }

    /// Lockstep: waits up to `timeout` for the command answering state `message_id` (or for
    /// a request, which the next cycle answers, or the client leaving). `any_new`: a command
    /// answering an earlier state will do (a motion's first, before the client has caught up
    /// with the states).
    pub fn await_command(
        &self,
        message_id: u64,
        timeout: Duration,
        any_new: bool,
    ) -> Option<RobotCommand> {
        let gen = self.session.as_ref()?.0;
        if self.faults.exchange_lost(message_id) {
            return None;
        }
        let (m, cv) = &*self.shared;
        let deadline = Instant::now() + timeout;
        let mut g = lock(m);
        loop {
            if let Some((cg, c, _)) = g.command {
                let fresh = c.message_id == message_id
                    || (any_new && c.message_id > g.applied && c.message_id < message_id);
                if cg == gen && fresh {
                    g.applied = c.message_id;
                    let arrived = g.command.map(|(_, _, t)| t);
                    drop(g);
                    self.round_trip(c.message_id, arrived);
                    return Some(c);
                }
            }
            let gone = g.client.as_ref().is_none_or(|c| c.generation != gen);
            let now = Instant::now();
            if gone || !g.requests.is_empty() || now >= deadline {
                return None;
            }
            g = cv
                .wait_timeout(g, deadline - now)
                .unwrap_or_else(PoisonError::into_inner)
                .0;
        }
    }

    /// Real time: the command answering state `message_id`, if it came in time.
    pub fn take_command(&self, message_id: u64) -> Option<RobotCommand> {
        let gen = self.session.as_ref()?.0;
        let f = &self.faults;
        if f.stalled(message_id) || f.lost(message_id, Direction::Command) {
            return None;
        }
        let mut g = lock(&self.shared.0);
        let (c, arrived) = g
            .command
            .filter(|(cg, c, _)| *cg == gen && c.message_id == message_id)
            .map(|(_, c, t)| (c, t))?;
        // delayed past this cycle's deadline (now): lost
        if arrived + f.delay(message_id) > Instant::now() {
            return None;
        }
        g.applied = c.message_id;
        drop(g);
        self.round_trip(c.message_id, Some(arrived));
        Some(c)
    }

    fn round_trip(&self, id: u64, arrived: Option<Instant>) {
        let (sid, sent) = self.sent[(id as usize) % SENT_RING];
        if let (true, Some(a)) = (sid == id, arrived) {
            let us = a.saturating_duration_since(sent).as_secs_f64() * 1e6;
            self.round_trips.borrow_mut().record(us);
        }
    }

    /// The joint velocities the motion's command asks of the twin.
    pub fn joint_command(&self, c: &RobotCommand, twin: &Twin) -> Option<Vector7> {
        self.session.as_ref()?.1.joint_command(c, twin)
    }

    /// After the cycle: a reflex or a finished motion answers the client's `Move`.
    pub fn after_cycle(&mut self, twin: &mut Twin, event: TickEvent, c: Option<&RobotCommand>) {
        let reply = match &mut self.session {
            Some((_, s, _, _)) => s.after_cycle(twin, event, c),
            None => None,
        };
        if let Some(b) = reply {
            self.write(&b);
        }
    }

    /// A zenoh command refused because an FCI motion has the robot.
    pub fn refused_zenoh_command(&mut self) {
        if self.totals.zenoh_commands_refused == 0 {
            self.log(
                "refusing zenoh commands: an FCI motion has the robot (one robot, one master)"
                    .into(),
            );
        }
        self.totals.zenoh_commands_refused += 1;
    }

    /// The totals so far.
    pub fn stats(&self) -> FciStats {
        let mut t = self.totals.clone();
        if let Some((_, s, _, _)) = &self.session {
            t.motions += s.motions;
            t.commands += s.commands;
            t.lost_cycles += s.lost;
            t.reflexes += s.reflexes;
        }
        let g = lock(&self.shared.0);
        t.refused_connections = g.refused;
        t.invalid = g.invalid;
        t.round_trip_us = self.round_trips.borrow().percentiles();
        t
    }
}

impl Drop for FciServer {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        self.retire();
        if let Some(c) = lock(&self.shared.0).client.take() {
            let _ = c.writer.shutdown(Shutdown::Both);
        }
        for t in self.threads.drain(..) {
            let _ = t.join();
        }
    }
}

fn accept_loop(listener: TcpListener, shared: Shared, stop: Arc<AtomicBool>) {
    while !stop.load(Ordering::Relaxed) {
        match listener.accept() {
            Ok((stream, peer)) => {
                let (shared, stop) = (shared.clone(), stop.clone());
                let _ = std::thread::Builder::new()
                    .name("fci-tcp".into())
                    .spawn(move || {
                        if let Err(e) = serve_client(stream, peer, &shared, &stop) {
                            let (m, cv) = &*shared;
                            lock(m).notes.push(format!("client {peer}: {e}"));
                            cv.notify_all();
                        }
                    });
            }
            Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => {
                std::thread::sleep(Duration::from_millis(20))
            }
            Err(_) => std::thread::sleep(Duration::from_millis(20)),
        }
    }
}

/// Why a connection ended other than by the client closing it.
#[derive(Debug, thiserror::Error)]
enum ClientError {
    #[error("{0}")]
    Io(#[from] std::io::Error),
    #[error("{0}")]
    Decode(#[from] franka_fci::DecodeError),
    #[error("the first request was not Connect")]
    NotConnect,
}

fn read_message(stream: &mut TcpStream) -> Result<Option<(CommandHeader, Vec<u8>)>, ClientError> {
    let mut h = [0u8; HEADER_SIZE];
    match stream.read_exact(&mut h) {
        Ok(()) => {}
        Err(e) if e.kind() == std::io::ErrorKind::UnexpectedEof => return Ok(None),
        Err(e) => return Err(e.into()),
    }
    let header = CommandHeader::decode(&h)?;
    if header.payload_len() > 1 << 16 {
        return Err(franka_fci::DecodeError::HeaderSize {
            what: "request",
            declared: header.size,
            got: HEADER_SIZE,
        }
        .into());
    }
    let mut payload = vec![0u8; header.payload_len()];
    stream.read_exact(&mut payload)?;
    Ok(Some((header, payload)))
}

fn serve_client(
    mut stream: TcpStream,
    peer: SocketAddr,
    shared: &Shared,
    stop: &AtomicBool,
) -> Result<(), ClientError> {
    stream.set_nodelay(true)?;
    let Some((header, payload)) = read_message(&mut stream)? else {
        return Ok(());
    };
    // Connect has the same layout in every version
    let Ok(Request::Connect { version, udp_port }) =
        Request::decode(Version::V5, &header, &payload)
    else {
        return Err(ClientError::NotConnect);
    };
    let (m, cv) = &**shared;
    let Some(v) = Version::from_number(version) else {
        let ours = if version > 5 { 10 } else { 5 };
        stream.write_all(&connect_response(
            header.command_id,
            Status::IncompatibleLibraryVersion,
            ours,
        ))?;
        let mut g = lock(m);
        g.refused += 1;
        g.notes.push(format!(
            "refused client {peer}: it speaks robot server version {version}; the twin speaks 5 \
             (libfranka 0.9) and 10 (libfranka 0.18 and newer)"
        ));
        cv.notify_all();
        return Ok(());
    };
    let generation = {
        let mut g = lock(m);
        if g.client.is_some() {
            g.refused += 1;
            g.notes.push(format!(
                "refused client {peer}: another client is connected"
            ));
            drop(g);
            stream.write_all(&connect_response(
                header.command_id,
                Status::IncompatibleLibraryVersion,
                version,
            ))?;
            return Ok(());
        }
        g.generation += 1;
        let generation = g.generation;
        g.client = Some(Client {
            generation,
            version: v,
            udp_peer: SocketAddr::new(peer.ip(), udp_port),
            writer: stream.try_clone()?,
        });
        generation
    };
    // the answer, then states stream from the next cycle on
    stream.write_all(&connect_response(
        header.command_id,
        Status::Success,
        version,
    ))?;
    cv.notify_all();
    let result = (|| -> Result<(), ClientError> {
        while !stop.load(Ordering::Relaxed) {
            let Some((header, payload)) = read_message(&mut stream)? else {
                return Ok(());
            };
            let request = Request::decode(v, &header, &payload)?;
            let mut g = lock(m);
            g.requests
                .push_back((generation, header.command_id, request));
            cv.notify_all();
        }
        Ok(())
    })();
    let mut g = lock(m);
    if g.client
        .as_ref()
        .is_some_and(|c| c.generation == generation)
    {
        g.client = None;
    }
    if result.is_err() {
        g.invalid += 1;
    }
    cv.notify_all();
    result
}

fn receive_loop(udp: UdpSocket, shared: Shared, stop: Arc<AtomicBool>) {
    let mut buf = [0u8; 1024];
    while !stop.load(Ordering::Relaxed) {
        let Ok((n, from)) = udp.recv_from(&mut buf) else {
            continue;
        };
        let (m, cv) = &*shared;
        let mut g = lock(m);
        let Some((gen, version)) = g
            .client
            .as_ref()
            .filter(|c| c.udp_peer == from)
            .map(|c| (c.generation, c.version))
        else {
            continue;
        };
        match RobotCommand::decode(version, &buf[..n]) {
            // the newest command stands; an older one arriving late does not replace it
            Ok(c)
                if g.command
                    .is_none_or(|(g0, old, _)| g0 != gen || c.message_id >= old.message_id) =>
            {
                g.command = Some((gen, c, Instant::now()));
                cv.notify_all();
            }
            Ok(_) => {}
            Err(_) => g.invalid += 1,
        }
    }
}

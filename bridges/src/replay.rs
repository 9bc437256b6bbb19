//! A recording published back over zenoh: at its recorded pace (or a multiple of it), as fast
//! as possible, or in lockstep against a live controller, each recorded robot state held
//! until the controller has answered it, so that its commands can be compared with the
//! recorded ones.

use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Condvar, Mutex};
use std::time::{Duration, Instant};

use enumset::EnumSet;
use mcap::read::{LinearReader, Options};
use mcap::records::Record;
use mcap::MessageStream;
use twin_bus::zenoh::key_expr::KeyExpr;
use twin_bus::zenoh::pubsub::{Publisher, Subscriber};
use twin_bus::zenoh::query::Queryable;
use twin_bus::zenoh::{Session, Wait};
use twin_protocol::topics::{
    self, CONTROLLER_DIAGNOSTICS, HUMAN_CAPSULES, ROBOT_COMMAND, SCENARIO,
};
use twin_protocol::{
    decode, parse_schema, BodyCapsules, JointVelocityCommand, Message, Prefix, RobotState,
    ScenarioReply, Stamp,
};
use twin_types::Chain;

use crate::record::{channel_encoding, channel_key, read_mcap, SCENARIO_ATTACHMENT};
pub use crate::record::{read_all, Decoded};
use crate::RecordError;

/// How fast to publish.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Pace {
    /// The recorded timing, times `rate` (2: twice as fast).
    Recorded { rate: f64 },
    /// No waiting between messages.
    AsFastAsPossible,
    /// Lockstep against a live controller: after each recorded robot state that was answered
    /// in the recording, wait (up to `timeout`) for the live controller's command answering
    /// it; recorded commands and diagnostics are not published.
    Step { timeout: Duration },
}

/// A replay's options.
#[derive(Debug, Clone)]
pub struct ReplayConfig {
    pub file: PathBuf,
    /// Key expressions of the recording to publish (empty: all).
    pub keys: Vec<String>,
    pub pace: Pace,
    /// Publish under this prefix instead of the recorded one.
    pub prefix: Option<Prefix>,
    /// Answer `scenario` queries with the recorded scenario (when the file has one).
    pub serve_scenario: bool,
}

/// What a replay did.
#[derive(Debug, Clone, Default)]
pub struct ReplayStats {
    pub published: BTreeMap<String, u64>,
    /// Step pace: the live controller's commands, one per answered state, in order.
    pub commands: Vec<JointVelocityCommand>,
    /// Step pace: the live commands against the recorded ones of the same states.
    pub comparison: Comparison,
    /// Why the file's reading stopped early (a cut recording), if it did.
    pub cut: Option<String>,
    /// Step pace: states of a real-time run, published marked lockstep.
    pub stepped_real_time: u64,
}

/// The live controller's commands against the recording's (step pace).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Comparison {
    /// Recorded commands a live one answered.
    pub compared: u64,
    /// Of those, equal to the recording bit for bit.
    pub equal: u64,
    /// The largest difference of a joint velocity (rad/s).
    pub max_difference: f64,
}

impl std::fmt::Display for Comparison {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} of {} commands equal to the recording (largest difference {:e} rad/s)",
            self.equal, self.compared, self.max_difference
        )
    }
}

impl Comparison {
    fn add(&mut self, live: &JointVelocityCommand, recorded: &JointVelocityCommand) {
        self.compared += 1;
        let bits = |c: &JointVelocityCommand| c.dq.map(f64::to_bits);
        if bits(live) == bits(recorded) {
            self.equal += 1;
        }
        for (a, b) in live.dq.iter().zip(&recorded.dq) {
            let d = (a - b).abs();
            // a NaN difference is the largest there is
            if d.is_nan() || d > self.max_difference {
                self.max_difference = if d.is_nan() { f64::INFINITY } else { d };
            }
        }
    }
}

/// The recorded key's prefix and topic: the key minus one of the contract's topic names (or
/// a person's capsules key).
pub fn split_prefix(key: &str) -> Option<(&str, &str)> {
    for (name, _) in topics::all() {
        if let Some(p) = key.strip_suffix(name).and_then(|p| p.strip_suffix('/')) {
            return Some((p, &key[p.len() + 1..]));
        }
    }
    let at = key.find(&format!("/{}/", HUMAN_CAPSULES.name))?;
    Some((&key[..at], &key[at + 1..]))
}

#[derive(Default)]
struct Answers {
    by_seq: BTreeMap<u64, JointVelocityCommand>,
}

/// The live controller's commands (lockstep), by the state seq they answer.
type Inbox = Arc<(Mutex<Answers>, Condvar)>;

/// How the recording is read: only the records that declare no more than they hold.
const READ: Options = Options::IgnoreEndMagic;

/// What one pass over the recording finds before anything is published.
struct Plan {
    /// A publisher per recorded key to publish (by recorded key).
    publishers: HashMap<String, Publisher<'static>>,
    /// Lockstep: the recorded states a command answered (only those wait for a live one).
    answered: BTreeSet<u64>,
    /// The prefix the recorded commands went out on.
    command_prefix: Option<String>,
}

/// Publishes the recording on `session` until its end or `stop`.
pub fn replay(
    session: &Session,
    cfg: &ReplayConfig,
    stop: &AtomicBool,
) -> Result<ReplayStats, RecordError> {
    let file = read_mcap(&cfg.file)?;
    // only the records that declare no more than they hold (the rest is reported as the cut)
    let sane = twin_mcap::bounded(&file);
    let bytes = sane.bytes;
    let step = matches!(cfg.pace, Pace::Step { .. });
    let plan = plan(session, cfg, bytes, step)?;
    let _scenario_service = serve_scenario(session, cfg, bytes)?;
    let answers = Inbox::default();
    let _commands = if step {
        Some(subscribe_commands(
            session,
            cfg,
            plan.command_prefix.clone(),
            &answers,
        )?)
    } else {
        None
    };
    if let Pace::Step { timeout } = cfg.pace {
        // the controller listens to every key before the first state goes out: a state it
        // missed would never be answered (a live tracker's status is for people watching,
        // not for the controller)
        let inputs = plan
            .publishers
            .iter()
            .filter(|(k, _)| {
                split_prefix(k).is_none_or(|(_, t)| t != twin_protocol::topics::LIVE_STATUS.name)
            })
            .map(|(_, p)| p);
        await_subscribers(inputs, timeout, stop)?;
    }
    let mut stats = publish(cfg, bytes, &plan, &answers, stop)?;
    if stats.cut.is_none() && !stop.load(Ordering::Relaxed) {
        stats.cut = sane.stopped.map(|s| s.to_string());
    }
    Ok(stats)
}

/// The recording's scenario attachment, if it has one.
fn recorded_scenario(bytes: &[u8]) -> Result<Option<String>, RecordError> {
    let mut scenario = None;
    for record in LinearReader::new_with_options(bytes, READ.into())? {
        match record {
            Ok(Record::Attachment { header, data, .. }) if header.name == SCENARIO_ATTACHMENT => {
                scenario = std::str::from_utf8(&data).ok().map(str::to_string);
            }
            Ok(_) => {}
            Err(_) => break,
        }
    }
    Ok(scenario)
}

/// One pass over the recording: a publisher for every key to publish (renamed to the
/// configured prefix, within the key filters; in lockstep not the recorded commands and
/// diagnostics, which the live controller replaces), and which states a command answered.
fn plan(
    session: &Session,
    cfg: &ReplayConfig,
    bytes: &[u8],
    step: bool,
) -> Result<Plan, RecordError> {
    let filters = cfg
        .keys
        .iter()
        .map(|k| {
            KeyExpr::try_from(k.as_str())
                .map(KeyExpr::into_owned)
                .map_err(|e| RecordError::KeyExpr(k.clone(), e))
        })
        .collect::<Result<Vec<_>, _>>()?;
    let rename = |key: &str| -> String {
        match (&cfg.prefix, split_prefix(key)) {
            (Some(p), Some((_, topic))) => format!("{}/{topic}", p.as_str()),
            _ => key.to_string(),
        }
    };
    let wanted = |key: &str| {
        let topic = split_prefix(key).map(|(_, t)| t);
        let skipped = step
            && matches!(topic, Some(t) if t == ROBOT_COMMAND.name || t == CONTROLLER_DIAGNOSTICS.name);
        !skipped
            && (filters.is_empty()
                || KeyExpr::try_from(key).is_ok_and(|k| filters.iter().any(|f| f.intersects(&k))))
    };
    let mut plan = Plan {
        publishers: HashMap::new(),
        answered: BTreeSet::new(),
        command_prefix: None,
    };
    for m in MessageStream::new_with_options(bytes, READ.into())?.map_while(Result::ok) {
        let Some(key) = channel_key(&m.channel) else {
            continue;
        };
        if let Some((p, t)) = split_prefix(&key) {
            if step && t == ROBOT_COMMAND.name {
                plan.command_prefix.get_or_insert_with(|| p.to_string());
                if let Ok(c) = decode::<JointVelocityCommand>(None, &m.data) {
                    plan.answered.insert(c.seq);
                }
            }
        }
        if !plan.publishers.contains_key(&key) && wanted(&key) {
            let out = rename(&key);
            let publisher = session
                .declare_publisher(out.clone())
                .wait()
                .map_err(|e| RecordError::Publish(out, e))?;
            plan.publishers.insert(key, publisher);
        }
    }
    Ok(plan)
}

/// Serves the recorded scenario when asked to and the recording has one, on the configured
/// prefix or the recorded one.
fn serve_scenario(
    session: &Session,
    cfg: &ReplayConfig,
    bytes: &[u8],
) -> Result<Option<Queryable<()>>, RecordError> {
    let Some(toml) = recorded_scenario(bytes)?.filter(|_| cfg.serve_scenario) else {
        return Ok(None);
    };
    let prefix = match &cfg.prefix {
        Some(p) => p.clone(),
        None => recorded_prefix(bytes, READ.into())
            .and_then(|p| Prefix::new(&p).ok())
            .unwrap_or_default(),
    };
    let name = scenario_name(&toml);
    let queryable = twin_bus::serve(session, &prefix, &SCENARIO, move || ScenarioReply {
        stamp: Stamp::now(),
        name: name.clone(),
        toml: toml.clone(),
    })
    .map_err(|e| RecordError::Publish(prefix.service_key(&SCENARIO), Box::new(e)))?;
    Ok(Some(queryable))
}

/// Lockstep: the live controller's commands into `answers`, by the state seq they answer.
fn subscribe_commands(
    session: &Session,
    cfg: &ReplayConfig,
    command_prefix: Option<String>,
    answers: &Inbox,
) -> Result<Subscriber<()>, RecordError> {
    let prefix = cfg
        .prefix
        .as_ref()
        .map(|p| p.as_str().to_string())
        .or(command_prefix)
        .unwrap_or_else(|| Prefix::default().as_str().to_string());
    let key = format!("{prefix}/{}", ROBOT_COMMAND.name);
    let a = answers.clone();
    session
        .declare_subscriber(key.clone())
        .callback(move |s| {
            let bytes = s.payload().to_bytes();
            if let Ok(c) = decode::<JointVelocityCommand>(None, &bytes) {
                let (m, cv) = &*a;
                m.lock()
                    .unwrap_or_else(|e| e.into_inner())
                    .by_seq
                    .insert(c.seq, c);
                cv.notify_all();
            }
        })
        .wait()
        .map_err(|e| RecordError::Subscribe(key, e))
}

/// Waits until every publisher has a subscriber (up to `timeout`, or `stop`).
fn await_subscribers<'a>(
    publishers: impl Iterator<Item = &'a Publisher<'static>>,
    timeout: Duration,
    stop: &AtomicBool,
) -> Result<(), RecordError> {
    let until = Instant::now() + timeout;
    for p in publishers {
        while !p.matching_status().wait().is_ok_and(|m| m.matching()) {
            if Instant::now() > until || stop.load(Ordering::Relaxed) {
                return Err(RecordError::NoSubscriber {
                    key: p.key_expr().to_string(),
                    timeout_s: timeout.as_secs_f64(),
                });
            }
            std::thread::sleep(Duration::from_millis(10));
        }
    }
    Ok(())
}

/// Publishes one message, counted by key.
fn put(
    p: &Publisher<'static>,
    data: &[u8],
    encoding: &str,
    stats: &mut ReplayStats,
) -> Result<(), RecordError> {
    let key = p.key_expr().as_str();
    p.put(data.to_vec())
        .encoding(encoding)
        .wait()
        .map_err(|e| RecordError::Publish(key.to_string(), e))?;
    *stats.published.entry(key.to_string()).or_default() += 1;
    Ok(())
}

/// Lockstep: waits for the live command answering `state` (if a recorded one did), compares
/// it with the recorded one and keeps it.
fn await_answer(
    state: &RobotState,
    plan: &Plan,
    answers: &Inbox,
    timeout: Duration,
    recorded: &mut std::iter::Peekable<impl Iterator<Item = JointVelocityCommand>>,
    stats: &mut ReplayStats,
) -> Result<(), RecordError> {
    if !plan.answered.contains(&state.seq) {
        return Ok(());
    }
    let (mutex, cv) = &**answers;
    let g = mutex.lock().unwrap_or_else(|e| e.into_inner());
    let (mut g, _) = cv
        .wait_timeout_while(g, timeout, |g| !g.by_seq.contains_key(&state.seq))
        .unwrap_or_else(|e| e.into_inner());
    let Some(c) = g.by_seq.remove(&state.seq) else {
        return Err(RecordError::NoCommand {
            seq: state.seq,
            timeout_s: timeout.as_secs_f64(),
        });
    };
    while let Some(r) = recorded.next_if(|r| r.seq <= state.seq) {
        if r.seq == state.seq {
            stats.comparison.add(&c, &r);
        }
    }
    stats.commands.push(c);
    Ok(())
}

/// The replay itself: every planned message at its pace. In lockstep the people's frames go
/// out by their own time, each before the first state of its time (the frame a controller in
/// lockstep waits for at that state), wherever the recorder happened to write it, and each
/// answered state waits for the live controller's command.
fn publish(
    cfg: &ReplayConfig,
    bytes: &[u8],
    plan: &Plan,
    answers: &Inbox,
    stop: &AtomicBool,
) -> Result<ReplayStats, RecordError> {
    let opts: EnumSet<Options> = READ.into();
    let step = matches!(cfg.pace, Pace::Step { .. });
    let mut stats = ReplayStats::default();
    let is_body =
        |key: &str| split_prefix(key).is_some_and(|(_, t)| t.starts_with(HUMAN_CAPSULES.name));
    let mut bodies = MessageStream::new_with_options(bytes, opts)?
        .map_while(Result::ok)
        .filter(|m| step && channel_key(&m.channel).is_some_and(|k| is_body(&k)))
        .peekable();
    let mut recorded_commands = MessageStream::new_with_options(bytes, opts)?
        .map_while(Result::ok)
        .filter(|m| {
            step && channel_key(&m.channel).is_some_and(|k| k.ends_with(ROBOT_COMMAND.name))
        })
        .filter_map(|m| decode::<JointVelocityCommand>(None, &m.data).ok())
        .peekable();
    let started = Instant::now();
    let mut first_log = None;
    for m in MessageStream::new_with_options(bytes, opts)? {
        if stop.load(Ordering::Relaxed) {
            break;
        }
        let m = match m {
            Ok(m) => m,
            Err(e) => {
                stats.cut = Some(Chain(&e).to_string());
                break;
            }
        };
        let Some(key) = channel_key(&m.channel) else {
            continue;
        };
        if step && is_body(&key) {
            continue;
        }
        let Some(publisher) = plan.publishers.get(&key) else {
            continue;
        };
        if let Pace::Recorded { rate } = cfg.pace {
            let first = *first_log.get_or_insert(m.log_time);
            let due = Duration::from_nanos(m.log_time.saturating_sub(first))
                .div_f64(rate.clamp(1e-3, 1e6));
            if let Some(wait) = due.checked_sub(started.elapsed()) {
                std::thread::sleep(wait);
            }
        }
        let encoding = channel_encoding(&m.channel);
        let state = (step && parse_schema(&encoding).is_ok_and(|(n, _)| n == RobotState::TYPE))
            .then(|| decode::<RobotState>(None, &m.data).ok())
            .flatten();
        if let Some(state) = &state {
            while let Some(b) = bodies.next_if(|b| body_time(b).is_none_or(|t| t <= state.time_s)) {
                if let Some(p) = channel_key(&b.channel).and_then(|k| plan.publishers.get(&k)) {
                    put(
                        p,
                        &b.data,
                        channel_encoding(&b.channel).as_str(),
                        &mut stats,
                    )?;
                }
            }
        }
        match &state {
            // a real-time run's state, stepped: marked lockstep, so that the controller answers
            // it whatever its age (the recorded stamp is the run's wall clock)
            Some(s) if s.stepping == twin_protocol::Stepping::RealTime => {
                let stepped = RobotState {
                    stepping: twin_protocol::Stepping::Lockstep,
                    ..*s
                };
                let mut buf = Vec::with_capacity(m.data.len());
                twin_protocol::encode(&stepped, &mut buf);
                put(publisher, &buf, encoding.as_str(), &mut stats)?;
                stats.stepped_real_time += 1;
            }
            _ => put(publisher, &m.data, encoding.as_str(), &mut stats)?,
        }
        if let (Pace::Step { timeout }, Some(state)) = (cfg.pace, &state) {
            await_answer(
                state,
                plan,
                answers,
                timeout,
                &mut recorded_commands,
                &mut stats,
            )?;
        }
    }
    Ok(stats)
}

/// The twin time a recorded body message belongs to (`None` if it does not decode).
fn body_time(m: &mcap::Message<'_>) -> Option<f64> {
    decode::<BodyCapsules>(None, &m.data).ok().map(|b| b.time_s)
}

/// The prefix of the first contract key in the recording.
fn recorded_prefix(bytes: &[u8], opts: EnumSet<Options>) -> Option<String> {
    MessageStream::new_with_options(bytes, opts)
        .ok()?
        .map_while(Result::ok)
        .find_map(|m| {
            let key = channel_key(&m.channel)?;
            split_prefix(&key).map(|(p, _)| p.to_string())
        })
}

/// The `name = "..."` of a scenario's TOML (empty when it has none).
fn scenario_name(toml: &str) -> String {
    toml.lines()
        .find_map(|l| {
            let (k, v) = l.split_once('=')?;
            (k.trim() == "name").then(|| v.trim().trim_matches('"').to_string())
        })
        .unwrap_or_default()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_split_into_prefix_and_topic() {
        assert_eq!(
            split_prefix("lab/twin1/robot/state"),
            Some(("lab/twin1", "robot/state"))
        );
        assert_eq!(
            split_prefix("twin/human/capsules/alice"),
            Some(("twin", "human/capsules/alice"))
        );
        assert_eq!(split_prefix("twin/other"), None);
        assert_eq!(scenario_name("# x\nname = \"plane-ogpm\"\n"), "plane-ogpm");
    }
}

//! Typed services: a queryable that answers with a [`Message`], and the query that asks it.

use std::time::Duration;

use twin_protocol::{encode, encoding, topics, Message, Prefix, ScenarioReply, Service, Stamp};
use zenoh::query::Queryable;
use zenoh::{Session, Wait};

use crate::{decode_sample, BusError};

/// Answers every query on `service` under `prefix` with `answer()`, encoded with its schema.
/// The callback runs on zenoh's thread: keep `answer` short.
pub fn serve<R: Message>(
    session: &Session,
    prefix: &Prefix,
    service: &Service<R>,
    answer: impl Fn() -> R + Send + Sync + 'static,
) -> Result<Queryable<()>, BusError> {
    let key = prefix.service_key(service);
    let enc = encoding::<R>();
    session
        .declare_queryable(key.clone())
        .callback(move |query| {
            let mut buf = Vec::new();
            encode(&answer(), &mut buf);
            let _ = query
                .reply(query.key_expr().clone(), buf)
                .encoding(enc.as_str())
                .wait();
        })
        .wait()
        .map_err(|source| BusError::Declare {
            what: "queryable",
            key,
            source,
        })
}

/// Serves a scenario on `scenario` under `prefix` (its name and TOML, stamped at each answer):
/// what the twin and the bridge to a real arm both serve the nodes that join them.
pub fn serve_scenario(
    session: &Session,
    prefix: &Prefix,
    name: &str,
    toml: String,
) -> Result<Queryable<()>, BusError> {
    let reply = ScenarioReply {
        stamp: Stamp::now(),
        name: name.to_string(),
        toml,
    };
    serve(session, prefix, &topics::SCENARIO, move || ScenarioReply {
        stamp: Stamp::now(),
        ..reply.clone()
    })
}

/// Asks `service` under `prefix` and returns the first answer that decodes as `R`, or `None`
/// when nobody answered within `timeout`.
pub fn query<R: Message>(
    session: &Session,
    prefix: &Prefix,
    service: &Service<R>,
    timeout: Duration,
) -> Result<Option<R>, BusError> {
    let key = prefix.service_key(service);
    let replies = session
        .get(key.clone())
        .timeout(timeout)
        .wait()
        .map_err(|source| BusError::Declare {
            what: "query",
            key,
            source,
        })?;
    while let Ok(reply) = replies.recv() {
        if let Ok(sample) = reply.result() {
            if let Ok(r) = decode_sample::<R>(sample) {
                return Ok(Some(r));
            }
        }
    }
    Ok(None)
}

//! The people the controller keeps away from, as their trackers reported them: each person's
//! newest body, the speed from their last two frames, who is due a newer frame (lockstep),
//! who has left, and who the cost cannot hold. Pure: the controller node feeds it from its
//! subscriber, the ideal-arm runner from its in-loop replay, and both fill the cycle and the
//! diagnostics through it, so the two cannot disagree.
//!
//! People are kept in the order of their ids, so the cost sums their distances in the same
//! order whichever tracker's message arrived first. A person the cost cannot hold (more than
//! [`MAX_PEOPLE`], or their capsules past its room) is never dropped: they are counted, and
//! the controller stops the arm while anyone is not held ([`PeopleFrame::unheld`]).
//!
//! What a cycle takes of them is one value, a [`PeopleFrame`]: the inbox fills it, the
//! controller's cycle reads it ([`crate::scenario::CycleInput`]); neither calls the other.

use arrayvec::ArrayVec;
use twin_protocol::Diagnostics;
use twin_types::{BodyCapsule, BodyCapsules, Segment};
use twin_world::{CostSpec, Scenario};

use crate::cost::{HumanDistance, MAX_PEOPLE, MAX_TRACKED_CAPSULES};
use crate::ssm::body_speed;

/// A person whose newest capsules are older than this (s) is stale: the controller acts as
/// if they stood where last seen, the activation full on and the task slowed.
pub const MAX_AGE_S: f64 = 0.1;

/// How fast a person not seen may have moved (m/s) unless the scenario's speed and
/// separation monitoring fixes `human_speed_m_s`: ISO 13855's walking speed.
pub const UNSEEN_SPEED_M_S: f64 = 1.6;

/// How far past their last seen capsules a person `age_s` old may be by now: `v_h` times the
/// age beyond `max_age_s` (the latency the stale threshold, and speed and separation
/// monitoring's reaction time T_r, already budget for). Zero for a fresh person, so the costs
/// and the separation are unchanged while the tracking holds; growing without bound while a
/// tracker is gone, so that the separation slows and then stops the arm as the uncertainty
/// reaches it, and it resumes when the person is seen again.
pub fn unseen_growth_m(age_s: f64, max_age_s: f64, v_h: f64) -> f64 {
    let g = v_h * (age_s - max_age_s);
    if g.is_finite() {
        g.max(0.0)
    } else {
        0.0
    }
}

/// People whose bodies are kept without allocating (four times what the cost holds: the rest
/// are still counted, with one allocation as each joins).
pub const ROOM: usize = 4 * MAX_PEOPLE;

/// One tracked person.
#[derive(Debug, Clone)]
pub struct Person {
    /// The newest body.
    pub body: BodyCapsules,
    /// The capsules of the frame before (the buffer is reused).
    prev: Vec<BodyCapsule>,
    /// The fastest capsule end point's speed between the last two frames (m/s).
    pub speed_m_s: f64,
    /// Messages received from this person.
    pub frames: u64,
    /// Past the wait for a frame due (lockstep): not waited for again until they publish.
    late: bool,
}

/// What the people amount to for one cycle.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct PeopleStatus {
    /// People tracked (held or not).
    pub tracked: usize,
    /// People of the scenario not seen yet: they may be anywhere, so they count as stale.
    pub missing: usize,
    /// Tracked people whose newest capsules are older than the limit, plus the missing.
    pub stale: usize,
    /// People the cost could not hold.
    pub over_capacity: usize,
    /// The oldest tracked body's age (s; 0 with nobody).
    pub oldest_age_s: f64,
    /// The fastest person's speed (m/s).
    pub speed_m_s: f64,
}

/// The people as one cycle sees them: whom the cost keeps away from (each grown by where they
/// may be since last seen), whether anyone is stale or not held, and how fast they move.
/// Filled by [`TrackedPeople::fill`] (or by hand), read by the controller's cycle; built
/// once per run and refilled each cycle without allocating.
#[derive(Debug, Clone)]
pub struct PeopleFrame {
    cost: Box<HumanDistance>,
    /// Someone tracked is stale, or a person of the scenario is missing: the controller acts
    /// as if each stood at the last seen place with the activation full on, and runs the task
    /// at [`crate::scenario::CAUTION_TASK_SCALE`] of its speed.
    pub caution: bool,
    /// Someone tracked could not be held by the cost: such a person may be anywhere, so the
    /// task and the null-space motion ramp down to a protective stop as SSM's does (by
    /// [`crate::ssm::SCALE_DECREASE_PER_CYCLE`] a cycle), and come back at
    /// [`crate::ssm::SCALE_RECOVERY_PER_CYCLE`] once everyone is held.
    pub unheld: bool,
    speed_m_s: f64,
    speeds: ArrayVec<(u64, f64), MAX_PEOPLE>,
    unseen_speed_m_s: f64,
}

impl Default for PeopleFrame {
    /// Nobody, with the default cost and ISO 13855's unseen speed.
    fn default() -> Self {
        PeopleFrame {
            cost: Box::default(),
            caution: false,
            unheld: false,
            speed_m_s: 0.0,
            speeds: ArrayVec::new(),
            unseen_speed_m_s: UNSEEN_SPEED_M_S,
        }
    }
}

impl PeopleFrame {
    /// Nobody yet, for a scenario's cycles: its human-distance cost's sharpness and cut-off,
    /// and how fast a person not seen may have moved (its speed and separation monitoring's
    /// fixed `human_speed_m_s`, else ISO 13855's [`UNSEEN_SPEED_M_S`]).
    pub fn of_scenario(scenario: &Scenario) -> Self {
        let mut f = PeopleFrame::default();
        if let CostSpec::HumanDistance { sharpness, cutoff } = scenario.cost {
            f.cost.sharpness = sharpness;
            f.cost.cutoff = cutoff;
        }
        f.unseen_speed_m_s = scenario
            .ssm
            .and_then(|s| s.human_speed_m_s)
            .filter(|v| v.is_finite() && *v >= 0.0)
            .unwrap_or(UNSEEN_SPEED_M_S);
        f
    }

    /// The people of the human-distance cost.
    pub fn cost(&self) -> &HumanDistance {
        &self.cost
    }

    /// The people of the cost, to clear and refill (no allocation).
    pub fn cost_mut(&mut self) -> &mut HumanDistance {
        &mut self.cost
    }

    /// The tracked people's speed (m/s; the fastest), measured from consecutive capsule
    /// frames (or by the tracker): speed and separation monitoring's v_h unless the scenario
    /// fixes it. A speed that is not finite is none. Clears each person's speed.
    pub fn set_speed(&mut self, v: f64) {
        self.speed_m_s = if v.is_finite() { v.max(0.0) } else { 0.0 };
        self.speeds.clear();
    }

    /// The fastest person's speed (m/s).
    pub fn speed_m_s(&self) -> f64 {
        self.speed_m_s
    }

    /// Each held person's speed (m/s), in the order the cost holds them, with a key naming
    /// the person across cycles ([`key_of`]): speed and separation monitoring then weighs each
    /// person at their own speed (and holds each one's peak). Cleared by
    /// [`PeopleFrame::set_speed`].
    pub fn set_people_speeds(&mut self, speeds: impl IntoIterator<Item = (u64, f64)>) {
        self.speeds.clear();
        for (key, v) in speeds {
            let v = if v.is_finite() { v.max(0.0) } else { 0.0 };
            if self.speeds.try_push((key, v)).is_err() {
                break;
            }
        }
    }

    /// Each held person's key and speed, as last set.
    pub fn speeds(&self) -> &[(u64, f64)] {
        &self.speeds
    }

    /// How fast a person not seen may have moved (m/s), for [`unseen_growth_m`].
    pub fn unseen_speed_m_s(&self) -> f64 {
        self.unseen_speed_m_s
    }
}

/// The inbox of tracked people, in id order.
#[derive(Debug, Clone)]
pub struct TrackedPeople {
    people: Vec<Person>,
    /// Ids the scenario names, and whether the wait for their first frame was given up: until
    /// they publish they may be anywhere (lockstep waits for them first).
    expected: Vec<(String, bool)>,
    frames: u64,
    left: u64,
    /// A hand-guiding operator's id and the segments of theirs that touch the handle, left
    /// out of the avoidance.
    contact: Option<(String, Vec<Segment>)>,
}

impl Default for TrackedPeople {
    fn default() -> Self {
        Self::new(&[])
    }
}

/// Whether the people are ready for a cycle at time `t` (lockstep).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Readiness {
    /// Every person's frame due at `t` is here (or they are late).
    Ready,
    /// A frame due at `t` has not arrived yet: the cycle should wait for it.
    Waiting,
}

impl TrackedPeople {
    /// Nobody yet; `expected` the ids the scenario names.
    pub fn new(expected: &[String]) -> Self {
        let mut expected: Vec<(String, bool)> =
            expected.iter().map(|id| (id.clone(), false)).collect();
        expected.sort();
        expected.dedup();
        TrackedPeople {
            people: Vec::with_capacity(ROOM),
            expected,
            frames: 0,
            left: 0,
            contact: None,
        }
    }

    /// The people of a scenario: its `[[people]]` and its operator, whose guiding hands and
    /// forearms ([`Segment::GUIDING`]) are left out of the avoidance.
    pub fn of_scenario(scenario: &twin_world::Scenario) -> Self {
        let mut ids: Vec<String> = scenario.people.iter().map(|p| p.id.clone()).collect();
        if let Some(o) = &scenario.operator {
            ids.push(o.id.clone());
        }
        Self::new(&ids).with_operator_of(scenario)
    }

    /// These people with the scenario's operator's guiding segments left out of the
    /// avoidance.
    pub fn with_operator_of(mut self, scenario: &twin_world::Scenario) -> Self {
        self.contact = scenario
            .operator
            .as_ref()
            .map(|o| (o.id.clone(), Segment::GUIDING.to_vec()));
        self
    }

    /// The segments of `person` left out of the avoidance.
    fn skip(&self, person: &str) -> &[Segment] {
        match &self.contact {
            Some((id, segments)) if id == person => segments,
            _ => &[],
        }
    }

    /// Takes a tracker's message: a person's newest body (copied into their buffers: no
    /// allocation once they are known), or, with no capsules, word that they left.
    pub fn update(&mut self, body: &BodyCapsules) {
        let at = self
            .people
            .binary_search_by(|p| p.body.person.as_str().cmp(&body.person));
        if let Ok(i) = at {
            // a tracker repeats its frame for a controller that joined late: nothing new
            let p = &self.people[i].body;
            if p.seq == body.seq && p.time_s == body.time_s && !body.left() {
                return;
            }
        }
        self.frames += 1;
        if body.left() {
            if let Ok(i) = at {
                self.people.remove(i);
            }
            // a person of the scenario who left is no longer expected either
            self.expected.retain(|(id, _)| *id != body.person);
            self.left += 1;
            return;
        }
        match at {
            Ok(i) => {
                let p = &mut self.people[i];
                let dt = body.recording_time_s - p.body.recording_time_s;
                std::mem::swap(&mut p.prev, &mut p.body.capsules);
                copy_body(&mut p.body, body);
                // the tracker's own measurement (a live suit's segment velocities), else the
                // last two frames differenced
                if let Some(v) = body
                    .measured_speed_m_s
                    .or_else(|| body_speed(&p.prev, &p.body.capsules, dt))
                {
                    p.speed_m_s = v;
                }
                p.frames += 1;
                p.late = false;
            }
            Err(i) => {
                let mut b = BodyCapsules {
                    seq: 0,
                    stamp: body.stamp,
                    person: String::with_capacity(body.person.len()),
                    time_s: 0.0,
                    recording_time_s: 0.0,
                    next_time_s: 0.0,
                    measured_speed_m_s: None,
                    capsules: Vec::with_capacity(body.capsules.len().max(Segment::COUNT)),
                };
                copy_body(&mut b, body);
                self.people.insert(
                    i,
                    Person {
                        body: b,
                        prev: Vec::with_capacity(body.capsules.len().max(Segment::COUNT)),
                        // a first frame's speed only where the tracker measured it
                        speed_m_s: body.measured_speed_m_s.unwrap_or(0.0),
                        frames: 1,
                        late: false,
                    },
                );
            }
        }
    }

    /// The people tracked, in id order.
    pub fn people(&self) -> &[Person] {
        &self.people
    }

    /// Body messages received (all people, departures included).
    pub fn frames(&self) -> u64 {
        self.frames
    }

    /// People who said they left.
    pub fn departures(&self) -> u64 {
        self.left
    }

    /// Scenario people not seen yet.
    pub fn missing(&self) -> usize {
        self.expected
            .iter()
            .filter(|(id, _)| self.find(id).is_none())
            .count()
    }

    fn find(&self, id: &str) -> Option<&Person> {
        self.people
            .binary_search_by(|p| p.body.person.as_str().cmp(id))
            .ok()
            .map(|i| &self.people[i])
    }

    /// Lockstep: whether every person's frame due at `t` is here, the scenario's people
    /// included before they first publish (a person past the wait, [`TrackedPeople::give_up`],
    /// is not waited for until they publish again).
    pub fn readiness(&self, t: f64) -> Readiness {
        let due = self
            .people
            .iter()
            .any(|p| !p.late && p.body.superseded_at(t));
        let unseen = self
            .expected
            .iter()
            .any(|(id, gave_up)| !gave_up && self.find(id).is_none());
        if due || unseen {
            Readiness::Waiting
        } else {
            Readiness::Ready
        }
    }

    /// Stops waiting for the people whose frame due at `t` has not come (their tracker lags or
    /// has gone) and for the scenario's people not seen yet: the first are kept where last
    /// seen, aging into stale, the second count as stale until they publish. Returns how many
    /// were given up.
    pub fn give_up(&mut self, t: f64) -> usize {
        let mut n = 0;
        for p in &mut self.people {
            if !p.late && p.body.superseded_at(t) {
                p.late = true;
                n += 1;
            }
        }
        for i in 0..self.expected.len() {
            if !self.expected[i].1 && self.find(&self.expected[i].0).is_none() {
                self.expected[i].1 = true;
                n += 1;
            }
        }
        n
    }

    /// What the people amount to at this moment, without touching a controller: `age_of` a
    /// body's age (s) on the run's clock, `max_age_s` the age past which a person is stale.
    /// Who is held follows [`crate::HumanDistance::push_person`]'s rule, in id order.
    pub fn status(&self, max_age_s: f64, age_of: impl Fn(&BodyCapsules) -> f64) -> PeopleStatus {
        let mut s = PeopleStatus {
            tracked: self.people.len(),
            missing: self.missing(),
            ..PeopleStatus::default()
        };
        let (mut held, mut capsules) = (0, 0);
        for p in &self.people {
            let skip = self.skip(&p.body.person);
            let n = p
                .body
                .capsules
                .iter()
                .filter(|c| !skip.contains(&c.segment))
                .count();
            if n == 0 {
                // nothing of them to avoid (all in contact): nothing to hold
            } else if held < MAX_PEOPLE && capsules + n <= MAX_TRACKED_CAPSULES {
                held += 1;
                capsules += n;
            } else {
                s.over_capacity += 1;
            }
            let age = age_of(&p.body);
            if age > max_age_s {
                s.stale += 1;
            }
            s.oldest_age_s = s.oldest_age_s.max(age);
            s.speed_m_s = s.speed_m_s.max(p.speed_m_s);
        }
        s.stale += s.missing;
        s
    }

    /// Fills `frame` for the next cycle: the people in id order, each grown by where they may
    /// be since last seen ([`unseen_growth_m`]), the caution (someone stale or missing), the
    /// people's speeds and who is not held; returns what [`TrackedPeople::status`] says.
    pub fn fill(
        &self,
        frame: &mut PeopleFrame,
        max_age_s: f64,
        age_of: impl Fn(&BodyCapsules) -> f64,
    ) -> PeopleStatus {
        let s = self.status(max_age_s, &age_of);
        let v_h = frame.unseen_speed_m_s;
        let cost = &mut *frame.cost;
        cost.clear();
        let mut not_held = 0;
        let mut held = [false; ROOM];
        for (k, p) in self.people.iter().enumerate() {
            let skip = self.skip(&p.body.person);
            let before = cost.people_held();
            let grow = unseen_growth_m(age_of(&p.body), max_age_s, v_h);
            if cost
                .push_person_grown(&p.body.capsules, skip, grow)
                .is_err()
            {
                not_held += 1;
            }
            if let Some(h) = held.get_mut(k) {
                *h = cost.people_held() > before;
            }
        }
        debug_assert_eq!(
            not_held, s.over_capacity,
            "status and the cost agree on who is held"
        );
        frame.set_speed(s.speed_m_s);
        // each held person's own speed, for separation monitoring person by person
        frame.set_people_speeds(
            self.people
                .iter()
                .enumerate()
                .filter(|(k, _)| held.get(*k).copied().unwrap_or(false))
                .map(|(_, p)| (key_of(&p.body.person), p.speed_m_s)),
        );
        frame.caution = s.stale > 0;
        frame.unheld = not_held > 0;
        s
    }

    /// The people's part of a cycle's diagnostics.
    pub fn diagnose(&self, s: &PeopleStatus, d: &mut Diagnostics) {
        let byte = |n: usize| n.min(u8::MAX as usize) as u8;
        d.people = byte(s.tracked);
        d.human_frames = self.frames;
        d.human_age_s = s.oldest_age_s;
        d.stale_people = byte(s.stale);
        d.people_over_capacity = byte(s.over_capacity);
    }
}

/// Copies `from`'s header and capsules into `to`, reusing `to`'s buffers.
fn copy_body(to: &mut BodyCapsules, from: &BodyCapsules) {
    to.seq = from.seq;
    to.stamp = from.stamp;
    to.time_s = from.time_s;
    to.recording_time_s = from.recording_time_s;
    to.next_time_s = from.next_time_s;
    to.measured_speed_m_s = from.measured_speed_m_s;
    if to.person != from.person {
        to.person.clear();
        to.person.push_str(&from.person);
    }
    to.capsules.clear();
    to.capsules.extend_from_slice(&from.capsules);
}

/// A person's key across cycles: FNV-1a of their id (the same in every process).
pub fn key_of(id: &str) -> u64 {
    id.bytes().fold(0xcbf2_9ce4_8422_2325, |h, b| {
        (h ^ b as u64).wrapping_mul(0x0100_0000_01b3)
    })
}

//! The run's summary: a few lines for a person.

use twin_node::RunReport;

/// A few lines for a person.
pub fn summary(r: &RunReport) -> String {
    let rep = &r.report;
    let errors = errors(r);
    // the distance line says what it measures: to the obstacle plane (the cost's point and
    // the arm's capsules); with people the human line below has the robot-human distance
    let distance = match (&rep.human, rep.min_capsule_distance_m) {
        (Some(_), _) => String::new(),
        (None, Some(c)) => format!(
            "min distance to the plane {:.4} m (the cost's point), {c:.4} m (the arm's capsules), ",
            rep.min_distance_m
        ),
        // (the largest float: no cost was evaluated, as in a torque scheme's cycles)
        (None, None) if rep.min_distance_m.is_finite() && rep.min_distance_m < f64::MAX => {
            format!("min clearance {:.4} (the cost's), ", rep.min_distance_m)
        }
        (None, None) => String::new(),
    };
    format!(
        "{} ({}, {} {}): {} cycles, {:.3} s in {:.3} s ({:.0}x real time)\n\
         {distance}null space active {:.0} %{}\n\
         robot errors: {errors}; missed cycles {}{}\n\
         loop latency p50 {:.0} us, p99 {:.0} us, max {:.0} us; controller p99 {:.1} us{}",
        rep.scenario,
        label(&rep.method),
        label(&r.setting),
        label(&r.stepping),
        rep.cycles,
        rep.duration_s,
        r.wall_time_s,
        rep.duration_s / r.wall_time_s.max(1e-9),
        100.0 * rep.null_space_active_fraction,
        match rep.tracking.as_ref().filter(|t| t.cycles > 0) {
            Some(t) => format!(
                "; the dynamic arm lagged its commands by {:.3} mrad on average, {:.3} mrad at most (joint {})",
                1e3 * t.mean_error_rad,
                1e3 * t.max_error_rad,
                t.max_error_joint
            ),
            None => String::new(),
        },
        r.missed_cycles,
        match r.late_commands {
            0 => String::new(),
            n => format!(", {n} commands came after their cycle (never acted on)"),
        },
        r.loop_latency_us.p50,
        r.loop_latency_us.p99,
        r.loop_latency_us.max,
        rep.cycle_time_us.p99,
        match &rep.human {
            Some(h) => format!(
                "\nhuman: {} people, {} body frames reached the controller at {:.1} Hz, \
                 oldest {:.0} ms; closest {:.4} m ({} - {}) at {:.2} s\n\
                 below 0.15 m {:.2} s, below S_p while moving towards them {:.3} s, \
                 someone stale {:.2} s{}",
                h.people,
                h.frames,
                h.rate_hz,
                1e3 * h.max_age_s,
                h.min_distance_m,
                h.closest_link.map_or("-", |l| l.name()),
                h.closest_segment.map_or("-", |s| s.mvn_name()),
                h.min_distance_at_s,
                h.time_below_0_15_m_s,
                h.time_below_sp_moving_s,
                h.time_stale_s,
                if h.over_capacity > 0 {
                    format!(
                        "\n{} people past the controller's capacity ({} held at most): \
                         protective stop for {:.2} s",
                        h.over_capacity,
                        controller::MAX_PEOPLE,
                        h.time_over_capacity_s
                    )
                } else {
                    String::new()
                },
            ),
            None => String::new(),
        },
    ) + &match &r.fci {
        Some(f) => format!(
            "\nFCI at {}: {} clients ({} refused), {} motions, {} commands, {} cycles lost, \
             {} motions ended by a reflex, round trip p50 {:.0} us p99 {:.0} us{}",
            f.address,
            f.connections,
            f.refused_connections,
            f.motions,
            f.commands,
            f.lost_cycles,
            f.reflexes,
            f.round_trip_us.p50,
            f.round_trip_us.p99,
            if f.zenoh_commands_refused > 0 {
                format!(
                    "; {} zenoh commands refused while an FCI motion had the robot",
                    f.zenoh_commands_refused
                )
            } else {
                String::new()
            }
        ),
        None => String::new(),
    }
}

/// The snake-case name an enum has in reports (`real_time`, `nsbm`, ...).
pub fn label(v: &impl serde::Serialize) -> String {
    match serde_json::to_value(v) {
        Ok(serde_json::Value::String(s)) => s,
        Ok(other) => other.to_string(),
        Err(_) => "?".into(),
    }
}

/// The reflexes of the run, each with when it came and how the stop went.
fn errors(r: &RunReport) -> String {
    if r.robot_errors.is_empty() {
        "none".to_string()
    } else {
        r.robot_errors
            .iter()
            .map(|e| {
                let stop = match e.stop_s {
                    Some(s) => format!(
                        "stopped in {s:.3} s, jerk-limited optimum {:.3} s",
                        e.optimal_stop_s
                    ),
                    None => "still braking at the end".into(),
                };
                let silent = match e.cycles_without_command {
                    0 => String::new(),
                    n => format!("{n} cycles without a command, "),
                };
                format!("{} at {:.3} s ({silent}{stop})", e.error.name(), e.t)
            })
            .collect::<Vec<_>>()
            .join(", ")
    }
}

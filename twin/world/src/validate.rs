//! A scenario's checks: every field against its range and the model, each error naming the
//! field (`Scenario::validate`), and the joint bounds with the scenario's overrides.

use twin_model::{Bound, JointLimits, ModelError, Vector7};

use crate::control::Method;
use crate::scenario::{CostSpec, EeCommand, Obstacle, Scenario, ScenarioError};

/// The errors of one scenario file, each naming its field.
struct Check<'a> {
    source_name: &'a str,
}

impl Check<'_> {
    fn range(&self, field: &str, allowed: &'static str, got: f64) -> ScenarioError {
        ScenarioError::OutOfRange {
            source_name: self.source_name.into(),
            field: field.into(),
            allowed,
            got,
        }
    }

    fn invalid(&self, field: &str, message: String) -> ScenarioError {
        ScenarioError::Invalid {
            source_name: self.source_name.into(),
            field: field.into(),
            message,
        }
    }

    /// `field` refused by the model.
    fn model(&self, field: &str, source: ModelError) -> ScenarioError {
        ScenarioError::Model {
            source_name: self.source_name.into(),
            field: field.into(),
            source: Box::new(source),
        }
    }

    /// `v` finite and in `[lo, hi]`.
    fn within(&self, field: &str, v: f64, lo: f64, hi: f64) -> Result<(), ScenarioError> {
        if v.is_finite() && (lo..=hi).contains(&v) {
            Ok(())
        } else {
            Err(self.range(field, "finite, within a plausible range", v))
        }
    }
}

/// A person's or the operator's id: 1 to 64 letters, digits, `-`, `_` or `.` (a key-expression
/// chunk).
fn valid_id(id: &str) -> bool {
    !id.is_empty()
        && id.len() <= 64
        && id
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.'))
}

impl Scenario {
    /// A copy with `change` made, checked as a file is (named by the scenario's name): the
    /// one way the launcher and the lab vary a scenario, so a changed field never runs unchecked.
    pub fn with_change(
        &self,
        change: impl FnOnce(&mut Scenario),
    ) -> Result<Scenario, ScenarioError> {
        let mut s = self.clone();
        change(&mut s);
        s.validate(&s.name.clone())?;
        Ok(s)
    }

    /// Checks every field against its range and the model; `source_name` names the file.
    /// The stages run in a fixed order, so a scenario with several errors always names the
    /// same one first.
    pub fn validate(&self, source_name: &str) -> Result<(), ScenarioError> {
        let c = Check { source_name };
        self.robot.dynamics.validate(source_name)?;
        self.validate_tool(&c)?;
        self.validate_sensor(&c)?;
        self.validate_operator(&c)?;
        self.validate_ssm(&c)?;
        self.validate_run(&c)?;
        self.validate_commands(source_name)?;
        self.validate_obstacle(&c)?;
        self.validate_cost(&c)?;
        self.validate_people(&c)?;
        self.validate_plane_cost(&c)
    }

    /// The tool beyond the sensor: masses and points within plausible ranges.
    fn validate_tool(&self, c: &Check) -> Result<(), ScenarioError> {
        if let Some(t) = &self.tool {
            let tool = t.tool();
            c.within("tool.mass_kg", tool.whole.mass, 0.0, 3.0)?;
            c.within(
                "tool.handle_mass_kg",
                tool.handle.mass,
                0.0,
                tool.whole.mass.max(3.0),
            )?;
            let points = [
                ("tool.com_m", tool.whole.com),
                ("tool.handle_com_m", tool.handle.com),
                ("tool.grip_m", tool.grip),
                ("tool.handle_sensor_m", tool.handle_sensor),
            ];
            for (field, p) in points {
                for (i, v) in p.iter().enumerate() {
                    c.within(&format!("{field}[{i}]"), *v, -1.0, 1.0)?;
                }
            }
        }
        Ok(())
    }

    /// The wrist sensor's noise, drift, dead band and biases.
    fn validate_sensor(&self, c: &Check) -> Result<(), ScenarioError> {
        if let Some(s) = &self.sensor {
            for (field, v, hi) in [
                ("sensor.force_noise_n", s.force_noise_n, 10.0),
                ("sensor.torque_noise_nm", s.torque_noise_nm, 1.0),
                ("sensor.force_drift_n", s.force_drift_n, 10.0),
                ("sensor.torque_drift_nm", s.torque_drift_nm, 1.0),
                ("sensor.drift_time_s", s.drift_time_s, 1e6),
                ("sensor.deadband_n", s.deadband_n, 50.0),
                ("sensor.deadband_nm", s.deadband_nm, 5.0),
            ] {
                c.within(field, v, 0.0, hi)?;
            }
            for (i, v) in s.force_bias_n.iter().chain(&s.torque_bias_nm).enumerate() {
                c.within(&format!("sensor bias [{i}]"), *v, -100.0, 100.0)?;
            }
        }
        Ok(())
    }

    /// The simulated operator: its path and hands in range, an admittance and a sensor to guide through, an id of its own.
    fn validate_operator(&self, c: &Check) -> Result<(), ScenarioError> {
        if let Some(o) = &self.operator {
            for (field, v, lo, hi) in [
                ("operator.extent_m", o.extent_m, 0.01, 1.5),
                ("operator.laps", o.laps, 0.0, 1000.0),
                ("operator.speed_m_s", o.speed_m_s, 1e-3, 2.0),
                ("operator.ramp_s", o.ramp_s, 0.0, 60.0),
                ("operator.start_s", o.start_s, 0.0, 1e6),
                ("operator.stiffness_n_m", o.stiffness_n_m, 1.0, 1e5),
                ("operator.damping_n_s_m", o.damping_n_s_m, 0.0, 1e4),
                (
                    "operator.rot_stiffness_nm_rad",
                    o.rot_stiffness_nm_rad,
                    0.0,
                    1e3,
                ),
                (
                    "operator.rot_damping_nm_s_rad",
                    o.rot_damping_nm_s_rad,
                    0.0,
                    1e3,
                ),
                ("operator.max_force_n", o.max_force_n, 0.0, 500.0),
                ("operator.max_torque_nm", o.max_torque_nm, 0.0, 50.0),
                ("operator.height_m", o.height_m, 1.0, 2.4),
                ("operator.floor_z_m", o.floor_z_m, -3.0, 1.0),
                ("operator.stand_m", o.stand_m, 0.1, 1.5),
            ] {
                c.within(field, v, lo, hi)?;
            }
            if !matches!(self.ee_command, EeCommand::Admittance { .. }) {
                return Err(c.invalid(
                    "operator",
                    "an operator guides the handle through the sensor: the end effector needs \
                     `ee_command = { kind = \"admittance\", ... }`"
                        .into(),
                ));
            }
            if self.sensor.is_none() {
                return Err(c.invalid(
                    "operator",
                    "the operator's wrench reaches the controller through the sensor: add a \
                     `[sensor]` table"
                        .into(),
                ));
            }
            if !valid_id(&o.id) || self.people.iter().any(|p| p.id == o.id) {
                return Err(c.invalid(
                    "operator.id",
                    format!("`{}` must be 1 to 64 letters, digits, `-`, `_` or `.`, and no other person's", o.id),
                ));
            }
        }
        Ok(())
    }

    /// Speed and separation monitoring's times, distances and speeds.
    fn validate_ssm(&self, c: &Check) -> Result<(), ScenarioError> {
        if let Some(ssm) = &self.ssm {
            for (field, v, max) in [
                ("ssm.reaction_time_s", ssm.reaction_time_s, 10.0),
                ("ssm.intrusion_distance_m", ssm.intrusion_distance_m, 2.0),
                ("ssm.human_uncertainty_m", ssm.human_uncertainty_m, 2.0),
                ("ssm.robot_uncertainty_m", ssm.robot_uncertainty_m, 2.0),
                (
                    "ssm.human_speed_m_s",
                    ssm.human_speed_m_s.unwrap_or(0.0),
                    10.0,
                ),
                ("ssm.min_human_speed_m_s", ssm.min_human_speed_m_s, 10.0),
            ] {
                if !(v.is_finite() && (0.0..=max).contains(&v)) {
                    return Err(c.range(field, "finite, from 0 to a plausible bound", v));
                }
            }
        }
        Ok(())
    }

    /// The run itself: gains, duration, task, the bounds and the start inside them, the activation and the method.
    fn validate_run(&self, c: &Check) -> Result<(), ScenarioError> {
        if !(self.tracking_gain.is_finite() && (0.0..=100.0).contains(&self.tracking_gain)) {
            return Err(c.range("tracking_gain", "[0, 100] 1/s", self.tracking_gain));
        }
        if !(self.duration_s.is_finite() && self.duration_s > 0.0 && self.duration_s <= 3600.0) {
            return Err(c.range("duration_s", "(0, 3600] s", self.duration_s));
        }
        self.task
            .selection()
            .validate()
            .map_err(|e| c.model("task", e))?;
        let limits = self.limits_in(c.source_name)?;
        limits
            .validate()
            .map_err(|e| c.model("bound_overrides", e))?;
        if let Err(v) = limits.check_position(&Vector7::from(self.start)) {
            return Err(ScenarioError::Bounds {
                source_name: c.source_name.into(),
                field: "start".into(),
                source: v,
            });
        }
        if let Some(n) = self.lost_cycles {
            if !(n.is_finite() && (0.0..=20.0).contains(&n)) {
                return Err(c.range("lost_cycles", "[0, 20]", n));
            }
        }
        let a = self.activation;
        if !(a.on.is_finite() && a.off.is_finite() && a.on < a.off) {
            return Err(c.invalid(
                "activation",
                format!("needs finite on < off, got on = {}, off = {}", a.on, a.off),
            ));
        }
        if !(a.speed.is_finite() && a.speed > 0.0 && a.speed <= 1.0) {
            return Err(c.range("activation.speed", "(0, 1]", a.speed));
        }
        if let Method::Gpm { gain, .. } = self.method {
            if !gain.is_finite() {
                return Err(c.range("method.gain", "finite numbers", gain));
            }
        }
        Ok(())
    }

    /// A plane obstacle: a finite, non-zero normal and finite offsets and speed.
    fn validate_obstacle(&self, c: &Check) -> Result<(), ScenarioError> {
        if let Obstacle::Plane {
            normal,
            start_offset,
            speed,
            stop_offset,
        } = &self.obstacle
        {
            for (i, v) in normal.iter().enumerate() {
                if !v.is_finite() {
                    return Err(c.range(&format!("obstacle.normal[{i}]"), "finite numbers", *v));
                }
            }
            let n = (normal[0] * normal[0] + normal[1] * normal[1] + normal[2] * normal[2]).sqrt();
            if n < 1e-9 {
                return Err(c.invalid("obstacle.normal", "must not be zero".into()));
            }
            for (field, v) in [
                ("obstacle.start_offset", start_offset),
                ("obstacle.speed", speed),
                ("obstacle.stop_offset", stop_offset),
            ] {
                if !v.is_finite() {
                    return Err(c.range(field, "finite numbers", *v));
                }
            }
        }
        Ok(())
    }

    /// The human-distance cost's sharpness and cut-off.
    fn validate_cost(&self, c: &Check) -> Result<(), ScenarioError> {
        if let CostSpec::HumanDistance { sharpness, cutoff } = self.cost {
            if !(sharpness.is_finite() && sharpness > 0.0) {
                return Err(c.range("cost.sharpness", "(0, inf) 1/m", sharpness));
            }
            if !(cutoff.is_finite() && cutoff > 0.0) {
                return Err(c.range("cost.cutoff", "(0, inf) m", cutoff));
            }
        }
        Ok(())
    }

    /// Each person: a valid id of their own, a finite place and heading, a leaving time not before 0.
    fn validate_people(&self, c: &Check) -> Result<(), ScenarioError> {
        for (k, p) in self.people.iter().enumerate() {
            if !valid_id(&p.id) {
                return Err(c.invalid(
                    &format!("people[{k}].id"),
                    format!(
                        "`{}` must be 1 to 64 letters, digits, `-`, `_` or `.`",
                        p.id
                    ),
                ));
            }
            if self.people[..k].iter().any(|q| q.id == p.id) {
                return Err(c.invalid(
                    &format!("people[{k}].id"),
                    format!("`{}` names two people", p.id),
                ));
            }
            for (i, v) in p.at.iter().chain([&p.yaw_deg]).enumerate() {
                if !v.is_finite() {
                    let field = if i < 3 {
                        format!("people[{k}].at[{i}]")
                    } else {
                        format!("people[{k}].yaw_deg")
                    };
                    return Err(c.range(&field, "finite numbers", *v));
                }
            }
            if let Some(t) = p.leave_s.filter(|t| !(t.is_finite() && *t >= 0.0)) {
                return Err(c.range(&format!("people[{k}].leave_s"), "[0, inf) s", t));
            }
        }
        Ok(())
    }

    /// A plane-distance cost needs a plane.
    fn validate_plane_cost(&self, c: &Check) -> Result<(), ScenarioError> {
        if matches!(self.cost, CostSpec::PlaneDistance { .. }) && self.obstacle == Obstacle::None {
            return Err(c.invalid(
                "cost",
                "plane_distance needs an obstacle of kind plane".into(),
            ));
        }
        Ok(())
    }

    fn validate_commands(&self, source_name: &str) -> Result<(), ScenarioError> {
        let (values, field): (&[f64], &str) = match &self.ee_command {
            EeCommand::Hold => return Ok(()),
            EeCommand::Circle {
                radius,
                speed,
                normal,
                ramp_s,
                ..
            } => {
                let n = normal.iter().map(|v| v * v).sum::<f64>().sqrt();
                if !(n.is_finite() && n > 1e-9) {
                    return Err(ScenarioError::Invalid {
                        source_name: source_name.into(),
                        field: "ee_command.normal".into(),
                        message: format!("must be a finite non-zero vector, got {normal:?}"),
                    });
                }
                for (field, v, ok, allowed) in [
                    (
                        "radius",
                        *radius,
                        *radius > 0.0 && *radius <= 1.0,
                        "(0, 1] m",
                    ),
                    ("speed", *speed, speed.abs() <= 1.0, "[-1, 1] m/s"),
                    (
                        "ramp_s",
                        *ramp_s,
                        *ramp_s >= 0.0 && *ramp_s <= 60.0,
                        "[0, 60] s",
                    ),
                ] {
                    if !(v.is_finite() && ok) {
                        return Err(ScenarioError::OutOfRange {
                            source_name: source_name.into(),
                            field: format!("ee_command.{field}"),
                            allowed,
                            got: v,
                        });
                    }
                }
                return Ok(());
            }
            EeCommand::Twist { twist, .. } => (twist, "ee_command.twist"),
            EeCommand::Admittance {
                wrench,
                mass_kg,
                inertia_kg_m2,
                damping_n_s_m,
                damping_nm_s,
                helping_gain,
                ..
            } => {
                if let Some(g) =
                    helping_gain.filter(|g| !(g.is_finite() && *g >= 0.0 && *g <= 20.0))
                {
                    return Err(ScenarioError::OutOfRange {
                        source_name: source_name.into(),
                        field: "ee_command.helping_gain".into(),
                        allowed: "[0, 20]",
                        got: g,
                    });
                }
                for (field, v) in [
                    ("mass_kg", mass_kg),
                    ("inertia_kg_m2", inertia_kg_m2),
                    ("damping_n_s_m", damping_n_s_m),
                    ("damping_nm_s", damping_nm_s),
                ] {
                    if let Some(v) = v.filter(|v| !(v.is_finite() && *v > 0.0 && *v < 1e4)) {
                        return Err(ScenarioError::OutOfRange {
                            source_name: source_name.into(),
                            field: format!("ee_command.{field}"),
                            allowed: "(0, 1e4)",
                            got: v,
                        });
                    }
                }
                (wrench, "ee_command.wrench")
            }
        };
        for (i, v) in values.iter().enumerate() {
            if !v.is_finite() {
                return Err(ScenarioError::OutOfRange {
                    source_name: source_name.into(),
                    field: format!("{field}[{i}]"),
                    allowed: "finite numbers",
                    got: *v,
                });
            }
        }
        Ok(())
    }

    /// Table 3.1 with the scenario's overrides.
    pub fn limits(&self) -> Result<JointLimits, ScenarioError> {
        self.limits_in(&self.name)
    }

    fn limits_in(&self, source_name: &str) -> Result<JointLimits, ScenarioError> {
        let mut l = JointLimits::panda();
        for (k, o) in self.bound_overrides.iter().enumerate() {
            if !(1..=7).contains(&o.joint) {
                return Err(ScenarioError::OutOfRange {
                    source_name: source_name.into(),
                    field: format!("bound_overrides[{k}].joint"),
                    allowed: "1..=7",
                    got: o.joint as f64,
                });
            }
            let i = o.joint - 1;
            match o.bound {
                Bound::Velocity => l.dq_max[i] = o.value,
                Bound::Acceleration => l.ddq_max[i] = o.value,
                Bound::Jerk => l.dddq_max[i] = o.value,
                Bound::Position => {
                    return Err(ScenarioError::Invalid {
                        source_name: source_name.into(),
                        field: format!("bound_overrides[{k}].bound"),
                        message: "position bounds cannot be overridden, only rates".into(),
                    })
                }
            }
        }
        Ok(l)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A guiding scenario with a bystander: a tool, a sensor, an operator and a person, so
    /// every stage has something to check.
    fn guided() -> Scenario {
        Scenario::from_toml_str_resolving(
            include_str!("../../../data/scenarios/guide-circle-yz-bystander.toml"),
            "guide-circle-yz-bystander",
            |_| Ok(include_str!("../../../data/payloads/drill-handle.toml").to_string()),
        )
        .unwrap()
    }

    /// The field the error names.
    fn field(s: &Scenario) -> String {
        match s.validate("t").unwrap_err() {
            ScenarioError::OutOfRange { field, .. }
            | ScenarioError::Invalid { field, .. }
            | ScenarioError::Model { field, .. }
            | ScenarioError::Bounds { field, .. }
            | ScenarioError::Rejected { field, .. } => field,
            e => panic!("not a field's error: {e}"),
        }
    }

    #[test]
    fn the_shipped_guiding_scenario_is_valid() {
        guided().validate("t").unwrap();
    }

    #[test]
    fn each_stage_names_the_field_it_refuses() {
        let mut s = guided();
        s.sensor.as_mut().unwrap().deadband_n = f64::NAN;
        assert_eq!(field(&s), "sensor.deadband_n");

        let mut s = guided();
        s.operator.as_mut().unwrap().height_m = 3.0;
        assert_eq!(field(&s), "operator.height_m");

        let mut s = guided();
        let id = s.people[0].id.clone();
        s.operator.as_mut().unwrap().id = id;
        assert_eq!(field(&s), "operator.id");

        let mut s = guided();
        s.tracking_gain = -1.0;
        assert_eq!(field(&s), "tracking_gain");

        let mut s = guided();
        s.duration_s = 0.0;
        assert_eq!(field(&s), "duration_s");

        let mut s = guided();
        s.activation.speed = 2.0;
        assert_eq!(field(&s), "activation.speed");

        let mut s = guided();
        s.people.push(s.people[0].clone());
        assert_eq!(field(&s), "people[1].id");

        let mut s = guided();
        s.people[0].id = "a b".into();
        assert_eq!(field(&s), "people[0].id");

        let mut s = guided();
        s.people[0].at[2] = f64::INFINITY;
        assert_eq!(field(&s), "people[0].at[2]");

        let mut s = guided();
        s.people[0].leave_s = Some(-1.0);
        assert_eq!(field(&s), "people[0].leave_s");
    }

    #[test]
    fn with_several_errors_the_earliest_stage_is_named() {
        let mut s = guided();
        s.people[0].leave_s = Some(-1.0);
        s.duration_s = 0.0;
        s.sensor.as_mut().unwrap().deadband_n = -1.0;
        assert_eq!(field(&s), "sensor.deadband_n");
    }

    #[test]
    fn a_field_the_model_refuses_keeps_the_refusal_as_its_cause() {
        use twin_types::Chain;
        let mut s = guided();
        s.task = crate::scenario::TaskSpec::Rows {
            rows: [false; 6],
            frame: twin_model::TaskFrame::default(),
        };
        assert_eq!(field(&s), "task");
        let e = s.validate("t").unwrap_err();
        assert!(matches!(e, ScenarioError::Model { .. }), "{e:?}");
        assert_eq!(e.to_string(), "scenario t: `task`");
        assert_eq!(
            Chain(&e).to_string(),
            "scenario t: `task`: a task must select between 1 and 6 rows, got 0"
        );

        let mut s = guided();
        s.start[3] = 10.0;
        assert_eq!(field(&s), "start");
        let e = s.validate("t").unwrap_err();
        assert!(matches!(e, ScenarioError::Bounds { .. }), "{e:?}");
        let text = Chain(&e).to_string();
        assert!(
            text.starts_with("scenario t: `start`: ") && text.contains("joint 4"),
            "{text}"
        );
    }

    #[test]
    fn ids_are_one_key_chunk() {
        assert!(valid_id("person-1_a.b"));
        assert!(!valid_id(""));
        assert!(!valid_id("a/b"));
        assert!(!valid_id(&"x".repeat(65)));
    }
}

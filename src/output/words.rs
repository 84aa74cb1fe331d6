//! What a run measured, in words: what held the arm back, why a goal is out of reach, which
//! pair of geoms blocked it. The loop reports these as values; summary.json, the run's line,
//! report.html and a sweep's `held_by` column all say them as written here.

use std::fmt;

use crate::sim::{HeldBack, HeldBy, Metrics, Offset, Unreachable};
use crate::world::PairReport;

impl fmt::Display for HeldBack {
    /// `joint NAME at its range end`, `actuator NAME at its force limit (forcerange LO to HI,
    /// gear G)`.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            HeldBack::RangeEnd { joint } => write!(f, "joint {joint} at its range end"),
            HeldBack::ForceLimit {
                actuator,
                force_range: (lo, hi),
                gear,
            } => write!(
                f,
                "actuator {actuator} at its force limit (forcerange {lo} to {hi}, gear {gear})"
            ),
        }
    }
}

impl fmt::Display for Offset {
    /// `12.3 mm`, or `12.3 mm and 4.5°` for a held orientation.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{:.1} mm", self.position * 1e3)?;
        match self.angle {
            Some(r) => write!(f, " and {:.1}°", r.to_degrees()),
            None => Ok(()),
        }
    }
}

impl fmt::Display for Unreachable {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Unreachable::Closest(off) => write!(
                f,
                "the closest static IK gets inside the joint ranges is {off} off"
            ),
            Unreachable::Alone(tasks) => {
                let each: Vec<String> = (tasks.iter())
                    .map(|(name, off)| {
                        format!("{name} is out of reach on its own ({off} off at best)")
                    })
                    .collect();
                f.write_str(&each.join("; "))
            }
            Unreachable::Together(tasks) => {
                let names: Vec<String> = tasks.iter().map(|(name, _)| name.clone()).collect();
                let offs: Vec<String> = tasks.iter().map(|(_, off)| off.to_string()).collect();
                write!(
                    f,
                    "{} cannot be met together (each can on its own): one static solve of every task leaves {} off",
                    and_list(&names),
                    and_list(&offs)
                )
            }
        }
    }
}

impl fmt::Display for PairReport {
    /// `A of body and B of body (d mm apart)`, as the run's line names a blocking pair.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{} of {} and {} of {} ({:.2} mm apart)",
            self.geoms[0],
            self.bodies[0],
            self.geoms[1],
            self.bodies[1],
            self.distance * 1e3
        )
    }
}

impl fmt::Display for HeldBy<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            HeldBy::Drive(held) => held.fmt(f),
            HeldBy::Pair(pair) => pair.fmt(f),
        }
    }
}

/// summary.json gives what held the arm back in words.
impl serde::Serialize for HeldBack {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_str(self)
    }
}

/// summary.json gives why a goal is out of reach in words.
impl serde::Serialize for Unreachable {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_str(self)
    }
}

/// `; held back by pairs 1.30 s (longest A of body and B of body, 1.12 s from t = 1.27 s)`,
/// for a run's line, or nothing when no pair held the arm back.
pub fn time_held(m: &Metrics) -> String {
    match m.blocked_time.first() {
        Some(longest) => format!(
            "; held back by pairs {:.2} s (longest {} of {} and {} of {}, {:.2} s from t = {:.2} s)",
            m.blocked_s,
            longest.geoms[0],
            longest.bodies[0],
            longest.geoms[1],
            longest.bodies[1],
            longest.seconds,
            longest.from_t
        ),
        None => String::new(),
    }
}

/// `a`, `a and b`, `a, b and c`.
fn and_list(items: &[String]) -> String {
    match items {
        [] => String::new(),
        [one] => one.clone(),
        [init @ .., last] => format!("{} and {last}", init.join(", ")),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn what_held_the_arm_and_why_a_goal_is_out_of_reach_read_as_sentences() {
        let joint = HeldBack::RangeEnd {
            joint: "wrist_1_joint".into(),
        };
        assert_eq!(joint.to_string(), "joint wrist_1_joint at its range end");
        let force = HeldBack::ForceLimit {
            actuator: "shoulder".into(),
            force_range: (-15.0, 15.0),
            gear: 1.0,
        };
        assert_eq!(
            serde_json::to_string(&force).unwrap(),
            r#""actuator shoulder at its force limit (forcerange -15 to 15, gear 1)""#
        );
        let off = |position, angle| Offset { position, angle };
        assert_eq!(
            Unreachable::Closest(off(0.01234, Some(0.1))).to_string(),
            "the closest static IK gets inside the joint ranges is 12.3 mm and 5.7° off"
        );
        let two = vec![
            ("a".to_string(), off(0.05, None)),
            ("b".into(), off(0.002, None)),
        ];
        assert_eq!(
            Unreachable::Together(two.clone()).to_string(),
            "a and b cannot be met together (each can on its own): one static solve of every task leaves 50.0 mm and 2.0 mm off"
        );
        assert_eq!(
            Unreachable::Alone(two).to_string(),
            "a is out of reach on its own (50.0 mm off at best); b is out of reach on its own (2.0 mm off at best)"
        );
        assert_eq!(
            and_list(&["x".into(), "y".into(), "z".into()]),
            "x, y and z"
        );
    }
}

//! The vehicle's side of the bus, described by a DBC: the state the live loop needs (speed,
//! SoC, gear, position; the engine's on/off if the DBC has it) decoded from its messages, and
//! the loop's command encoded into the message whose signal name contains "demand".
//!
//! Signals are found by name (ASCII case-insensitive): speed — a name containing `speed`
//! (`VehicleSpeed`); SoC — `soc`; gear — `gear`; position — `position` or `distance`; engine —
//! `engine` (optional). Units come from the DBC: speed in m/s, km/h or mph; SoC as a fraction
//! (no unit) or in %; position in m or km. A state is complete when the message carrying the
//! position arrives, with the latest values of the others (which may travel in the same message).

use ems::supervisor::{Command, StateReport};

use crate::dbc::{Database, DbcError, MessageDef, SignalDef};
use crate::frame::Frame;

/// One signal the loop reads or writes: its message and signal, and the factor from its DBC unit
/// to SI (multiply the DBC value to get SI).
#[derive(Debug, Clone, PartialEq)]
pub struct Bound {
    pub message: MessageDef,
    pub signal: SignalDef,
    pub to_si: f64,
}

impl Bound {
    fn key(&self) -> (u32, bool) {
        (self.message.id, self.message.extended)
    }
}

/// Where the state and the command are on the bus.
#[derive(Debug, Clone, PartialEq)]
pub struct VehicleBus {
    pub speed: Bound,
    pub soc: Bound,
    pub gear: Bound,
    pub position: Bound,
    pub engine_on: Option<Bound>,
    pub demand: Bound,
    /// Optional status signals of the command (`Segment`, `DeadlineMissed`, `RuleBasedFallback`,
    /// `SolveTime` in ms, `KnownAhead` in m), found by exact name in any message.
    pub status: Vec<(StatusField, Bound)>,
}

/// A command field besides the demand that a DBC may carry.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StatusField {
    Segment,
    DeadlineMissed,
    RuleBasedFallback,
    SolveTimeMs,
    KnownAheadM,
}

const STATUS_NAMES: [(&str, StatusField); 5] = [
    ("Segment", StatusField::Segment),
    ("DeadlineMissed", StatusField::DeadlineMissed),
    ("RuleBasedFallback", StatusField::RuleBasedFallback),
    ("SolveTime", StatusField::SolveTimeMs),
    ("KnownAhead", StatusField::KnownAheadM),
];

fn file_error(db: &Database, reason: String) -> DbcError {
    DbcError::File {
        file: db.source.clone(),
        reason,
    }
}

/// The one signal whose name contains one of `parts`, with its unit's factor to SI.
fn find(
    db: &Database,
    what: &str,
    parts: &[&str],
    exclude: &[&str],
    units: &[(&str, f64)],
) -> Result<Option<Bound>, DbcError> {
    let mut found: Vec<(&MessageDef, &SignalDef)> = Vec::new();
    for p in parts {
        for (m, s) in db.signals_named(p) {
            let lower = s.name.to_ascii_lowercase();
            if exclude.iter().any(|x| lower.contains(x)) || found.iter().any(|(_, f)| f == &s) {
                continue;
            }
            found.push((m, s));
        }
    }
    match found.as_slice() {
        [] => Ok(None),
        [(m, s)] => {
            let unit = s.unit.trim();
            let to_si = units
                .iter()
                .find(|(u, _)| u.eq_ignore_ascii_case(unit))
                .map(|(_, f)| *f)
                .ok_or_else(|| {
                    let known: Vec<&str> = units.iter().map(|(u, _)| *u).collect();
                    file_error(
                        db,
                        format!(
                            "{what} signal {}.{} has unit {unit:?}; expected one of {known:?}",
                            m.name, s.name
                        ),
                    )
                })?;
            Ok(Some(Bound {
                message: (*m).clone(),
                signal: (*s).clone(),
                to_si,
            }))
        }
        many => Err(file_error(
            db,
            format!(
                "{} signals could be the {what} ({}); the DBC must have one",
                many.len(),
                many.iter()
                    .map(|(m, s)| format!("{}.{}", m.name, s.name))
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
        )),
    }
}

fn required(
    db: &Database,
    what: &str,
    b: Option<Bound>,
    parts: &[&str],
) -> Result<Bound, DbcError> {
    b.ok_or_else(|| {
        file_error(
            db,
            format!(
                "no {what} signal (a signal name containing {})",
                parts.join(" or ")
            ),
        )
    })
}

const NO_UNIT: [(&str, f64); 2] = [("", 1.0), ("-", 1.0)];

impl VehicleBus {
    /// The state and command signals of a DBC.
    pub fn from_dbc(db: &Database) -> Result<VehicleBus, DbcError> {
        let speed_units = [
            ("m/s", 1.0),
            ("km/h", 1.0 / 3.6),
            ("kph", 1.0 / 3.6),
            ("mph", 0.447_04),
        ];
        // "speed" also matches engine or motor speeds and the loop's own status: left out.
        let speed = find(
            db,
            "speed",
            &["speed"],
            &["engine", "motor", "wheel"],
            &speed_units,
        )?;
        let speed = required(db, "vehicle speed", speed, &["speed"])?;
        let soc_units = [("", 1.0), ("-", 1.0), ("1", 1.0), ("%", 0.01)];
        let soc = required(
            db,
            "SoC",
            find(db, "SoC", &["soc"], &[], &soc_units)?,
            &["soc"],
        )?;
        let gear = find(db, "gear", &["gear"], &[], &NO_UNIT)?;
        let gear = required(db, "gear", gear, &["gear"])?;
        let pos_units = [("m", 1.0), ("km", 1000.0)];
        let position = find(db, "position", &["position", "distance"], &[], &pos_units)?;
        let position = required(db, "position", position, &["position", "distance"])?;
        let engine_on = find(
            db,
            "engine on/off",
            &["engine"],
            &["speed", "torque"],
            &NO_UNIT,
        )?;
        let demand = find(db, "demand", &["demand"], &[], &NO_UNIT)?;
        let demand = required(db, "demand", demand, &["demand"])?;
        let mut status = Vec::new();
        for (name, field) in STATUS_NAMES {
            for m in &db.messages {
                if let Some(s) = m.signal(name) {
                    status.push((
                        field,
                        Bound {
                            message: m.clone(),
                            signal: s.clone(),
                            to_si: 1.0,
                        },
                    ));
                }
            }
        }
        Ok(VehicleBus {
            speed,
            soc,
            gear,
            position,
            engine_on,
            demand,
            status,
        })
    }

    fn state_signals(&self) -> Vec<&Bound> {
        let mut v = vec![&self.speed, &self.soc, &self.gear];
        v.extend(self.engine_on.as_ref());
        v.push(&self.position);
        v
    }

    /// Whether frames with this identifier carry part of the state.
    pub fn is_state(&self, id: u32, extended: bool) -> bool {
        self.state_signals()
            .iter()
            .any(|b| b.key() == (id, extended))
    }

    /// Whether frames with this identifier carry the command (the loop's own output).
    pub fn is_command(&self, id: u32, extended: bool) -> bool {
        self.demand.key() == (id, extended)
            || self.status.iter().any(|(_, b)| b.key() == (id, extended))
    }

    /// The frames of a state, the position's last (so that a reader completes the state on it).
    pub fn state_frames(&self, s: &StateReport) -> Result<Vec<Frame>, DbcError> {
        let mut values: Vec<(&Bound, f64)> = vec![
            (&self.speed, s.speed_mps),
            (&self.soc, s.soc),
            (&self.gear, f64::from(s.gear)),
        ];
        if let (Some(b), Some(on)) = (&self.engine_on, s.engine_on) {
            values.push((b, if on { 1.0 } else { 0.0 }));
        }
        values.push((&self.position, s.position_m));
        encode_grouped(&values)
    }

    /// The frames of a command: the demand's message, and the status messages the DBC has.
    pub fn command_frames(&self, c: &Command) -> Result<Vec<Frame>, DbcError> {
        let mut values: Vec<(&Bound, f64)> = vec![(&self.demand, c.demand)];
        for (field, b) in &self.status {
            let v = match field {
                StatusField::Segment => c.segment as f64,
                StatusField::DeadlineMissed => f64::from(u8::from(c.deadline_missed)),
                StatusField::RuleBasedFallback => f64::from(u8::from(c.controller == "rule-based")),
                StatusField::SolveTimeMs => c.solve_time_ms,
                StatusField::KnownAheadM => c.known_ahead_m,
            };
            // A status value beyond its signal's range is sent at the range's end.
            values.push((b, v.clamp(b.signal.min, b.signal.max.max(b.signal.min))));
        }
        encode_grouped(&values)
    }
}

/// SI values into their messages' payloads, one frame per message, in first-mention order.
fn encode_grouped(values: &[(&Bound, f64)]) -> Result<Vec<Frame>, DbcError> {
    let mut frames: Vec<(&MessageDef, Vec<u8>)> = Vec::new();
    for (b, si) in values {
        let i = match frames.iter().position(|(m, _)| *m == &b.message) {
            Some(i) => i,
            None => {
                frames.push((&b.message, vec![0u8; b.message.size]));
                frames.len() - 1
            }
        };
        b.signal
            .encode(&b.message.name, si / b.to_si, &mut frames[i].1)?;
    }
    // The position (last value) must be in the last frame: move its message to the end.
    if let Some((last, _)) = values.last() {
        if let Some(i) = frames.iter().position(|(m, _)| *m == &last.message) {
            let f = frames.remove(i);
            frames.push(f);
        }
    }
    frames
        .into_iter()
        .map(|(m, data)| {
            Frame::new(m.id, m.extended, data.len() > 8, &data).ok_or_else(|| DbcError::File {
                file: m.name.clone(),
                reason: "not a frame".into(),
            })
        })
        .collect()
}

/// What a frame meant to the [`StateAssembler`].
#[derive(Debug, Clone, PartialEq)]
pub enum StateFrame {
    /// Not a state message.
    NotState,
    /// A part of the state, kept for the next complete one.
    Part,
    /// The position arrived: the state, complete.
    State(StateReport),
    /// The position arrived before every other part had been seen once.
    Incomplete(&'static str),
    /// A state message of the wrong length or with a value that is not a number.
    Bad(String),
}

/// Builds states from the bus: the latest value of each signal, completed by the position.
#[derive(Debug, Clone)]
pub struct StateAssembler {
    bus: VehicleBus,
    speed: Option<f64>,
    soc: Option<f64>,
    gear: Option<f64>,
    engine_on: Option<bool>,
}

impl StateAssembler {
    pub fn new(bus: VehicleBus) -> Self {
        StateAssembler {
            bus,
            speed: None,
            soc: None,
            gear: None,
            engine_on: None,
        }
    }

    pub fn bus(&self) -> &VehicleBus {
        &self.bus
    }

    /// Takes one frame.
    pub fn frame(&mut self, f: &Frame) -> StateFrame {
        if !self.bus.is_state(f.id, f.extended) {
            return StateFrame::NotState;
        }
        let mut position = None;
        let key = (f.id, f.extended);
        for b in self.bus.state_signals() {
            if b.key() != key {
                continue;
            }
            if f.data().len() != b.message.size {
                return StateFrame::Bad(format!(
                    "{} has {} bytes, the DBC says {}",
                    b.message.name,
                    f.data().len(),
                    b.message.size
                ));
            }
            let v = b.signal.decode(f.data()) * b.to_si;
            if !v.is_finite() {
                return StateFrame::Bad(format!("{}.{} = {v}", b.message.name, b.signal.name));
            }
            let slot = if b == &self.bus.speed {
                &mut self.speed
            } else if b == &self.bus.soc {
                &mut self.soc
            } else if b == &self.bus.gear {
                &mut self.gear
            } else if Some(b) == self.bus.engine_on.as_ref() {
                self.engine_on = Some(v != 0.0);
                continue;
            } else {
                position = Some(v);
                continue;
            };
            *slot = Some(v);
        }
        let Some(position_m) = position else {
            return StateFrame::Part;
        };
        match (self.speed, self.soc, self.gear) {
            (Some(speed_mps), Some(soc), Some(gear)) => {
                if !(0.0..=255.0).contains(&gear) || gear.fract() != 0.0 {
                    return StateFrame::Bad(format!("gear {gear} is not a gear"));
                }
                StateFrame::State(StateReport {
                    position_m,
                    speed_mps,
                    soc,
                    gear: gear as u8,
                    engine_on: self.engine_on,
                })
            }
            (None, _, _) => StateFrame::Incomplete("speed"),
            (_, None, _) => StateFrame::Incomplete("SoC"),
            _ => StateFrame::Incomplete("gear"),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn shipped() -> VehicleBus {
        let db =
            Database::parse(include_str!("../../../data/can/hevmpc.dbc"), "hevmpc.dbc").unwrap();
        VehicleBus::from_dbc(&db).unwrap()
    }

    #[test]
    fn the_shipped_dbc_names_every_signal() {
        let b = shipped();
        assert_eq!(b.speed.signal.name, "VehicleSpeed");
        assert_eq!(b.soc.signal.name, "BatterySoC");
        assert_eq!(b.gear.signal.name, "Gear");
        assert_eq!(b.position.signal.name, "PositionAlongRoute");
        assert_eq!(b.demand.signal.name, "MotorDemand");
        assert!(b.engine_on.is_none());
        assert_eq!(b.status.len(), 5);
    }

    #[test]
    fn a_state_goes_through_the_bus_exactly() {
        let bus = shipped();
        let s = StateReport {
            position_m: 1_234.567_891,
            speed_mps: 19.412_345_6,
            soc: 0.613_579_2,
            gear: 5,
            engine_on: None,
        };
        let frames = bus.state_frames(&s).unwrap();
        assert_eq!(frames.len(), 4);
        assert_eq!(frames.last().unwrap().id, 0x103, "the position last");
        let mut a = StateAssembler::new(bus);
        let got: Vec<StateFrame> = frames.iter().map(|f| a.frame(f)).collect();
        assert_eq!(
            &got[..3],
            &[StateFrame::Part, StateFrame::Part, StateFrame::Part]
        );
        assert_eq!(got[3], StateFrame::State(s));
        let other = Frame::classic(0x3A0, &[0; 8]).unwrap();
        assert_eq!(a.frame(&other), StateFrame::NotState);
        let short = Frame::classic(0x100, &[0; 4]).unwrap();
        assert!(matches!(a.frame(&short), StateFrame::Bad(_)));
    }

    #[test]
    fn a_position_before_the_rest_is_incomplete() {
        let bus = shipped();
        let mut a = StateAssembler::new(bus.clone());
        let frames = bus
            .state_frames(&StateReport {
                position_m: 0.0,
                speed_mps: 10.0,
                soc: 0.6,
                gear: 3,
                engine_on: None,
            })
            .unwrap();
        assert_eq!(a.frame(&frames[3]), StateFrame::Incomplete("speed"));
    }

    #[test]
    fn units_and_ambiguity_are_read_from_the_dbc() {
        let text = include_str!("../../../data/can/hevmpc.dbc")
            .replace("\"m/s\"", "\"km/h\"")
            .replace("[0|1] \"\" HEVMPC", "[0|100] \"%\" HEVMPC");
        let db = Database::parse(&text, "kmh.dbc").unwrap();
        let b = VehicleBus::from_dbc(&db).unwrap();
        assert!((b.speed.to_si - 1.0 / 3.6).abs() < 1e-15 && b.soc.to_si == 0.01);
        let two = include_str!("../../../data/can/hevmpc.dbc")
            .replace("SG_ Gear :", "SG_ VehicleSpeed2 :");
        let e = VehicleBus::from_dbc(&Database::parse(&two, "two.dbc").unwrap()).unwrap_err();
        assert!(e.to_string().contains("could be the speed"), "{e}");
        let none =
            include_str!("../../../data/can/hevmpc.dbc").replace("MotorDemand", "MotorTorque");
        let e = VehicleBus::from_dbc(&Database::parse(&none, "none.dbc").unwrap()).unwrap_err();
        assert!(e.to_string().contains("no demand signal"), "{e}");
    }
}

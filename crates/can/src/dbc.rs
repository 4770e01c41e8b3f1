//! Signals described by a DBC file: the file is parsed by the `can-dbc` crate; this module
//! decodes and encodes the signals' bits (Intel and Motorola byte order, signed and unsigned
//! integers, IEEE float and double via `SIG_VALTYPE_`), with their factor and offset.
//! Multiplexed signals are left out (no message hevmpc reads or writes uses them).

use std::path::Path;

use can_dbc::{ByteOrder, MessageId, MultiplexIndicator, SignalExtendedValueType, ValueType};

/// What went wrong with a DBC file or a signal.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DbcError {
    #[error("{file}: {reason}")]
    File { file: String, reason: String },
    #[error("{message}.{signal}: {reason}")]
    Signal {
        message: String,
        signal: String,
        reason: String,
    },
}

/// How a signal's bits hold its value.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Encoding {
    Unsigned,
    Signed,
    Float32,
    Float64,
}

/// One signal of a message.
#[derive(Debug, Clone, PartialEq)]
pub struct SignalDef {
    pub name: String,
    /// DBC start bit: the least significant bit (Intel) or the most significant (Motorola).
    pub start_bit: u32,
    pub size: u32,
    pub little_endian: bool,
    pub encoding: Encoding,
    pub factor: f64,
    pub offset: f64,
    pub min: f64,
    pub max: f64,
    pub unit: String,
}

/// One message: identifier, payload length and signals.
#[derive(Debug, Clone, PartialEq)]
pub struct MessageDef {
    pub name: String,
    pub id: u32,
    pub extended: bool,
    pub size: usize,
    pub signals: Vec<SignalDef>,
}

/// A DBC file's messages.
#[derive(Debug, Clone, PartialEq)]
pub struct Database {
    /// Where it came from (for messages).
    pub source: String,
    pub messages: Vec<MessageDef>,
}

fn numeric(v: &can_dbc::NumericValue) -> f64 {
    match *v {
        can_dbc::NumericValue::Uint(u) => u as f64,
        can_dbc::NumericValue::Int(i) => i as f64,
        can_dbc::NumericValue::Double(d) => d,
    }
}

impl Database {
    /// Parses DBC text; `source` names it in errors.
    pub fn parse(text: &str, source: &str) -> Result<Database, DbcError> {
        let file = |reason: String| DbcError::File {
            file: source.to_string(),
            reason,
        };
        let dbc = can_dbc::Dbc::try_from(text)
            .map_err(|e| file(format!("not a valid DBC file: {e:?}")))?;
        let mut messages = Vec::new();
        for m in &dbc.messages {
            let (id, extended) = match m.id {
                MessageId::Standard(id) => (u32::from(id), false),
                MessageId::Extended(id) => (id, true),
            };
            let size = m.size as usize;
            if size > crate::frame::MAX_DATA {
                return Err(file(format!(
                    "message {} has {size} bytes, more than a CAN FD frame's 64",
                    m.name
                )));
            }
            let mut signals = Vec::new();
            for s in &m.signals {
                if s.multiplexer_indicator != MultiplexIndicator::Plain {
                    continue;
                }
                let ext = dbc
                    .signal_extended_value_type_list
                    .iter()
                    .find(|x| x.message_id == m.id && x.signal_name == s.name)
                    .map(|x| x.signal_extended_value_type);
                let encoding = match (ext, s.value_type) {
                    (Some(SignalExtendedValueType::IEEEfloat32Bit), _) => Encoding::Float32,
                    (Some(SignalExtendedValueType::IEEEdouble64bit), _) => Encoding::Float64,
                    (_, ValueType::Signed) => Encoding::Signed,
                    (_, ValueType::Unsigned) => Encoding::Unsigned,
                };
                // Checked before narrowing: a DBC may say anything (the fuzzer found 2³² − 1).
                let max_bits = (crate::frame::MAX_DATA * 8) as u64;
                if s.start_bit >= max_bits || s.size == 0 || s.size > 64 {
                    return Err(DbcError::Signal {
                        message: m.name.clone(),
                        signal: s.name.clone(),
                        reason: format!(
                            "start bit {} and size {} are outside any frame (start < {max_bits}, size 1–64)",
                            s.start_bit, s.size
                        ),
                    });
                }
                let def = SignalDef {
                    name: s.name.clone(),
                    start_bit: s.start_bit as u32,
                    size: s.size as u32,
                    little_endian: s.byte_order == ByteOrder::LittleEndian,
                    encoding,
                    factor: s.factor,
                    offset: s.offset,
                    min: numeric(&s.min),
                    max: numeric(&s.max),
                    unit: s.unit.clone(),
                };
                def.check(&m.name, size)?;
                signals.push(def);
            }
            messages.push(MessageDef {
                name: m.name.clone(),
                id,
                extended,
                size,
                signals,
            });
        }
        Ok(Database {
            source: source.to_string(),
            messages,
        })
    }

    /// Reads and parses a DBC file (any 8-bit encoding: bytes that are not UTF-8 are replaced).
    pub fn open(path: &Path) -> Result<Database, DbcError> {
        let bytes = std::fs::read(path).map_err(|e| DbcError::File {
            file: path.display().to_string(),
            reason: format!("cannot read: {e}"),
        })?;
        Database::parse(
            &String::from_utf8_lossy(&bytes),
            &path.display().to_string(),
        )
    }

    /// The message with this identifier.
    pub fn by_id(&self, id: u32, extended: bool) -> Option<&MessageDef> {
        self.messages
            .iter()
            .find(|m| m.id == id && m.extended == extended)
    }

    pub fn by_name(&self, name: &str) -> Option<&MessageDef> {
        self.messages.iter().find(|m| m.name == name)
    }

    /// Every (message, signal) whose signal name contains `part` (ASCII case-insensitive).
    pub fn signals_named(&self, part: &str) -> Vec<(&MessageDef, &SignalDef)> {
        let part = part.to_ascii_lowercase();
        self.messages
            .iter()
            .flat_map(|m| m.signals.iter().map(move |s| (m, s)))
            .filter(|(_, s)| s.name.to_ascii_lowercase().contains(&part))
            .collect()
    }
}

/// The frame bit positions of a signal, least significant bit of the raw value first.
fn bit_positions(s: &SignalDef) -> Vec<u32> {
    if s.little_endian {
        (s.start_bit..s.start_bit + s.size).collect()
    } else {
        // Motorola: from the most significant bit down the "sawtooth" numbering.
        let mut pos = s.start_bit;
        let mut msb_first = Vec::with_capacity(s.size as usize);
        for _ in 0..s.size {
            msb_first.push(pos);
            pos = if pos.is_multiple_of(8) {
                pos + 15
            } else {
                pos - 1
            };
        }
        msb_first.reverse();
        msb_first
    }
}

impl SignalDef {
    fn err(&self, message: &str, reason: impl Into<String>) -> DbcError {
        DbcError::Signal {
            message: message.to_string(),
            signal: self.name.clone(),
            reason: reason.into(),
        }
    }

    fn check(&self, message: &str, size: usize) -> Result<(), DbcError> {
        let width_ok = match self.encoding {
            Encoding::Float32 => self.size == 32,
            Encoding::Float64 => self.size == 64,
            _ => (1..=64).contains(&self.size),
        };
        if !width_ok {
            return Err(self.err(message, format!("{} bits do not fit its type", self.size)));
        }
        if !(self.factor.is_finite() && self.factor != 0.0 && self.offset.is_finite()) {
            return Err(self.err(message, "factor must be finite and non-zero, offset finite"));
        }
        if let Some(p) = bit_positions(self)
            .into_iter()
            .find(|&p| p as usize >= size * 8)
        {
            return Err(self.err(
                message,
                format!("bit {p} is outside the message's {size} bytes"),
            ));
        }
        Ok(())
    }

    /// The raw bits of this signal in `data`.
    fn raw(&self, data: &[u8]) -> u64 {
        let mut raw = 0u64;
        for (k, p) in bit_positions(self).into_iter().enumerate() {
            let bit = (data[(p / 8) as usize] >> (p % 8)) & 1;
            raw |= u64::from(bit) << k;
        }
        raw
    }

    /// The physical value in `data` (which must be the message's length).
    pub fn decode(&self, data: &[u8]) -> f64 {
        let raw = self.raw(data);
        let v = match self.encoding {
            Encoding::Unsigned => raw as f64,
            Encoding::Signed => {
                let shift = 64 - self.size;
                ((raw << shift) as i64 >> shift) as f64
            }
            Encoding::Float32 => f64::from(f32::from_bits(raw as u32)),
            Encoding::Float64 => f64::from_bits(raw),
        };
        v * self.factor + self.offset
    }

    /// Writes the physical value `value` into `data`; refused if it is not finite or does not fit
    /// the signal's bits.
    pub fn encode(&self, message: &str, value: f64, data: &mut [u8]) -> Result<(), DbcError> {
        if !value.is_finite() {
            return Err(self.err(message, format!("{value} is not a number it can carry")));
        }
        let scaled = (value - self.offset) / self.factor;
        let raw: u64 = match self.encoding {
            Encoding::Float32 => u64::from((scaled as f32).to_bits()),
            Encoding::Float64 => scaled.to_bits(),
            Encoding::Unsigned | Encoding::Signed => {
                let r = scaled.round();
                let (lo, hi) = if self.encoding == Encoding::Signed {
                    let half = 2f64.powi(self.size as i32 - 1);
                    (-half, half - 1.0)
                } else {
                    (0.0, 2f64.powi(self.size as i32) - 1.0)
                };
                if r < lo || r > hi {
                    return Err(self.err(
                        message,
                        format!("{value} {} does not fit its {} bits", self.unit, self.size),
                    ));
                }
                (r as i64) as u64
            }
        };
        for (k, p) in bit_positions(self).into_iter().enumerate() {
            let byte = &mut data[(p / 8) as usize];
            let mask = 1u8 << (p % 8);
            if (raw >> k) & 1 == 1 {
                *byte |= mask;
            } else {
                *byte &= !mask;
            }
        }
        Ok(())
    }
}

impl MessageDef {
    /// Every signal's physical value, in the DBC's order; `None` if `data` is not the message's
    /// length.
    pub fn decode(&self, data: &[u8]) -> Option<Vec<(&str, f64)>> {
        (data.len() == self.size).then(|| {
            self.signals
                .iter()
                .map(|s| (s.name.as_str(), s.decode(data)))
                .collect()
        })
    }

    pub fn signal(&self, name: &str) -> Option<&SignalDef> {
        self.signals.iter().find(|s| s.name == name)
    }

    /// The payload with these signals set (the others zero).
    pub fn encode(&self, values: &[(&str, f64)]) -> Result<Vec<u8>, DbcError> {
        let mut data = vec![0u8; self.size];
        for (name, v) in values {
            let s = self.signal(name).ok_or_else(|| DbcError::Signal {
                message: self.name.clone(),
                signal: name.to_string(),
                reason: "no such signal in the message".into(),
            })?;
            s.encode(&self.name, *v, &mut data)?;
        }
        Ok(data)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An extended-id message with a Motorola signed 12-bit signal across two bytes, an Intel
    /// 10-bit one with factor and offset, and an IEEE float; the expected bytes and values are
    /// cantools 40.2.3's (`encode_message` / `decode_message`) for the same file.
    const TEST_DBC: &str = r#"VERSION ""

NS_ :

BS_:

BU_: A

BO_ 2566914048 Test: 8 A
 SG_ Moto12 : 3|12@0- (0.5,-10) [-1000|1000] "deg" A
 SG_ Intel10 : 20|10@1+ (2,100) [100|2146] "rpm" A
 SG_ F32 : 32|32@1- (1,0) [-1e9|1e9] "" A

SIG_VALTYPE_ 2566914048 F32 : 1;
"#;

    fn hex(s: &str) -> Vec<u8> {
        (0..s.len())
            .step_by(2)
            .map(|i| u8::from_str_radix(&s[i..i + 2], 16).unwrap())
            .collect()
    }

    #[test]
    fn signals_encode_and_decode_as_cantools_does() {
        let db = Database::parse(TEST_DBC, "test.dbc").unwrap();
        let m = db
            .by_id(0x1900_0000, true)
            .expect("extended id without its flag bit");
        assert_eq!((m.name.as_str(), m.size), ("Test", 8));
        let data = m
            .encode(&[("Moto12", -333.5), ("Intel10", 1500.0), ("F32", 3.25)])
            .unwrap();
        assert_eq!(data, hex("0d79c02b00005040"));
        let v = m.decode(&hex("a1b2c3d4e5f60718")).unwrap();
        assert_eq!(v[0], ("Moto12", 207.0));
        assert_eq!(v[1], ("Intel10", 764.0));
        assert!((v[2].1 - 1.757_299_092_982_666_3e-24).abs() < 1e-30);
        assert_eq!(m.decode(&[0; 7]), None, "a payload of the wrong length");
    }

    #[test]
    fn the_shipped_dbc_matches_cantools() {
        let db = Database::parse(
            include_str!("../../../data/can/hevmpc.dbc"),
            "data/can/hevmpc.dbc",
        )
        .unwrap();
        let speed = db.by_name("VehicleSpeed").unwrap();
        assert_eq!(speed.id, 0x100);
        assert_eq!(
            speed.encode(&[("VehicleSpeed", 19.4)]).unwrap(),
            hex("6666666666663340")
        );
        let gear = db.by_name("GearState").unwrap();
        assert_eq!(gear.encode(&[("Gear", 5.0)]).unwrap(), [5]);
        let status = db.by_name("HevmpcStatus").unwrap();
        let bytes = status
            .encode(&[
                ("Segment", 1234.0),
                ("DeadlineMissed", 1.0),
                ("RuleBasedFallback", 0.0),
                ("SolveTime", 3.21),
                ("KnownAhead", 7950.0),
            ])
            .unwrap();
        assert_eq!(bytes, hex("d20400000505387c"));
        // Doubles carry a value exactly.
        let x = 0.612_345_678_901_234_5;
        let soc = db.by_name("BatteryState").unwrap();
        let d = soc.encode(&[("BatterySoC", x)]).unwrap();
        assert_eq!(soc.decode(&d).unwrap()[0].1, x);
        assert_eq!(db.signals_named("demand").len(), 1);
    }

    #[test]
    fn bad_files_and_values_are_named() {
        let e = Database::parse("BO_ nonsense", "bad.dbc").unwrap_err();
        assert!(e.to_string().starts_with("bad.dbc: not a valid DBC"), "{e}");
        let outside = TEST_DBC.replace("20|10@1+", "60|10@1+");
        let e = Database::parse(&outside, "o.dbc").unwrap_err().to_string();
        assert!(e.contains("Intel10") && e.contains("outside"), "{e}");
        // Found by the fuzz harness: a start bit near 2³² overflowed the bit arithmetic.
        for bad in [
            "4294967295|10@1+",
            "20|0@1+",
            "20|65@1+",
            "18446744073709551615|10@1+",
        ] {
            let text = TEST_DBC.replace("20|10@1+", bad);
            if let Err(e) = Database::parse(&text, "big.dbc") {
                assert!(e.to_string().contains("outside"), "{bad}: {e}");
            }
        }
        let db = Database::parse(TEST_DBC, "t.dbc").unwrap();
        let m = db.by_name("Test").unwrap();
        let e = m.encode(&[("Intel10", 1e9)]).unwrap_err().to_string();
        assert!(
            e.contains("Test.Intel10") && e.contains("does not fit"),
            "{e}"
        );
        assert!(m.encode(&[("Intel10", f64::NAN)]).is_err());
        assert!(m.encode(&[("Nope", 1.0)]).is_err());
    }
}

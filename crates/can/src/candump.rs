//! can-utils' log format, as `candump -L` prints and `canplayer` reads it:
//! `(1700000000.123456) can0 1A0#0011223344556677`. Standard identifiers have 3 hex digits,
//! extended ones 8; `##F` starts a CAN FD payload (F: its flags nibble); `R` marks a remote
//! request. Error frames (identifier flag 0x20000000) and remote requests are not data: they
//! are reported as such, so a reader can count and skip them.

use crate::frame::Frame;

/// One log line.
#[derive(Debug, Clone, PartialEq)]
pub struct LogLine {
    /// Timestamp, s.
    pub t_s: f64,
    pub interface: String,
    pub frame: Frame,
}

/// Why a line is not a data frame.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum LineError {
    #[error("not a candump -L line (expected `(SECONDS) IFACE ID#DATA`)")]
    Shape,
    #[error("timestamp `{0}` is not a number of seconds")]
    Timestamp(String),
    #[error("identifier `{0}` is not 3 or 8 hex digits in range")]
    Id(String),
    #[error("payload `{0}` is not whole hex bytes (at most 8, or 64 for CAN FD)")]
    Data(String),
    #[error("a remote request frame (no data)")]
    Remote,
    #[error("an error frame")]
    ErrorFrame,
}

/// The CAN_ERR_FLAG bit of an 8-digit identifier.
const ERROR_FLAG: u32 = 0x2000_0000;

fn hex_bytes(s: &str) -> Option<Vec<u8>> {
    if !s.len().is_multiple_of(2) {
        return None;
    }
    (0..s.len())
        .step_by(2)
        .map(|i| u8::from_str_radix(s.get(i..i + 2)?, 16).ok())
        .collect()
}

/// Parses one line (surrounding whitespace ignored; anything after the frame, such as
/// candump's ` T`/` R` direction marks, is ignored too).
pub fn parse_line(line: &str) -> Result<LogLine, LineError> {
    let mut parts = line.split_whitespace();
    let (ts, iface, frame) = match (parts.next(), parts.next(), parts.next()) {
        (Some(a), Some(b), Some(c)) => (a, b, c),
        _ => return Err(LineError::Shape),
    };
    let t = ts
        .strip_prefix('(')
        .and_then(|s| s.strip_suffix(')'))
        .ok_or(LineError::Shape)?;
    let t_s: f64 = t
        .parse()
        .ok()
        .filter(|v: &f64| v.is_finite() && *v >= 0.0)
        .ok_or_else(|| LineError::Timestamp(t.to_string()))?;
    let (id_text, rest) = frame.split_once('#').ok_or(LineError::Shape)?;
    if !id_text.bytes().all(|b| b.is_ascii_hexdigit()) || !matches!(id_text.len(), 3 | 8) {
        return Err(LineError::Id(id_text.to_string()));
    }
    let raw = u32::from_str_radix(id_text, 16).map_err(|_| LineError::Id(id_text.to_string()))?;
    let extended = id_text.len() == 8;
    if extended && raw & ERROR_FLAG != 0 {
        return Err(LineError::ErrorFrame);
    }
    let (fd, payload) = match rest.strip_prefix('#') {
        Some(fd_rest) => {
            let mut chars = fd_rest.chars();
            match chars.next() {
                Some(c) if c.is_ascii_hexdigit() => (true, chars.as_str()),
                _ => return Err(LineError::Data(rest.to_string())),
            }
        }
        None => (false, rest),
    };
    if !fd && payload.starts_with(['R', 'r']) {
        return Err(LineError::Remote);
    }
    let data = hex_bytes(payload).ok_or_else(|| LineError::Data(payload.to_string()))?;
    let frame =
        Frame::new(raw, extended, fd, &data).ok_or_else(|| match data.len() > 8 && !fd {
            true => LineError::Data(payload.to_string()),
            false => LineError::Id(id_text.to_string()),
        })?;
    Ok(LogLine {
        t_s,
        interface: iface.to_string(),
        frame,
    })
}

/// The log line of a frame (no newline), as `candump -L` prints it: microsecond timestamp,
/// uppercase hex, 3-digit standard and 8-digit extended identifiers.
pub fn format_line(t_s: f64, interface: &str, frame: &Frame) -> String {
    let t = if t_s.is_finite() && t_s >= 0.0 {
        t_s
    } else {
        0.0
    };
    let us = (t * 1e6).round() as u64;
    let id = if frame.extended {
        format!("{:08X}", frame.id)
    } else {
        format!("{:03X}", frame.id)
    };
    let data: String = frame.data().iter().map(|b| format!("{b:02X}")).collect();
    let sep = if frame.fd { "##0" } else { "#" };
    format!(
        "({:010}.{:06}) {interface} {id}{sep}{data}",
        us / 1_000_000,
        us % 1_000_000
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn candumps_own_lines_parse() {
        let l = parse_line("(1700000000.123456) can0 1A0#0011223344556677").unwrap();
        assert_eq!(l.t_s, 1_700_000_000.123456);
        assert_eq!(l.interface, "can0");
        assert_eq!(
            (l.frame.id, l.frame.extended, l.frame.fd),
            (0x1A0, false, false)
        );
        assert_eq!(
            l.frame.data(),
            [0, 0x11, 0x22, 0x33, 0x44, 0x55, 0x66, 0x77]
        );
        let e = parse_line("(0.5) vcan1 12345678#DEAD").unwrap();
        assert_eq!((e.frame.id, e.frame.extended), (0x1234_5678, true));
        assert_eq!(e.frame.data(), [0xDE, 0xAD]);
        let fd = parse_line("(1.0) can0 123##1112233").unwrap();
        assert!(fd.frame.fd);
        assert_eq!(fd.frame.data(), [0x11, 0x22, 0x33]);
        assert_eq!(parse_line("(2.0) can0 7FF#").unwrap().frame.data(), []);
        // candump -L -x adds a direction mark after the frame.
        assert!(parse_line("(2.0) can0 100#01 R").is_ok());
    }

    #[test]
    fn what_is_not_a_data_frame_is_said() {
        for (line, want) in [
            ("", LineError::Shape),
            ("garbage", LineError::Shape),
            ("1.0 can0 100#00", LineError::Shape),
            ("(x) can0 100#00", LineError::Timestamp("x".into())),
            ("(1.0) can0 1000#00", LineError::Id("1000".into())),
            ("(1.0) can0 800#00", LineError::Id("800".into())),
            ("(1.0) can0 100#0", LineError::Data("0".into())),
            (
                "(1.0) can0 100#000102030405060708",
                LineError::Data("000102030405060708".into()),
            ),
            ("(1.0) can0 100#R", LineError::Remote),
            (
                "(1.0) can0 20000080#0000000000000000",
                LineError::ErrorFrame,
            ),
        ] {
            assert_eq!(parse_line(line), Err(want), "{line:?}");
        }
    }

    #[test]
    fn lines_written_read_back() {
        for f in [
            Frame::classic(0x3A0, &[1, 2, 3, 4, 5, 6, 7, 8]).unwrap(),
            Frame::classic(0x1ABC_DEF0, &[0xFF]).unwrap(),
            Frame::new(0x10, false, true, &[7; 12]).unwrap(),
        ] {
            let line = format_line(12.345_678, "can0", &f);
            let back = parse_line(&line).unwrap();
            assert_eq!(back.frame, f, "{line}");
            assert!((back.t_s - 12.345_678).abs() < 1e-9);
        }
        assert_eq!(
            format_line(1.5, "can0", &Frame::classic(0x1A0, &[0xAB]).unwrap()),
            "(0000000001.500000) can0 1A0#AB"
        );
    }
}

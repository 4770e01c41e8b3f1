//! Horizon reconstructor: rebuilds the slope profile ahead of the car from the message stream.
//!
//! - Offsets are unwrapped into one continuous path coordinate: a 13-bit offset is read as the
//!   position in [car − trailing, car − trailing + 8191) that it is congruent to (mod 8191).
//! - A POSITION on another path index, or a jump of more than `max_jump_m`, resets the profile.
//! - Slope pieces are kept sorted and non-overlapping; a newer message replaces what it overlaps
//!   (duplicates and retransmissions are idempotent, order within a cycle does not matter).
//!   "Slope linear" spans [offset, offset + distance1]; a "slope step" value holds until the next
//!   profile point, so the last step's extent is unknown until another point arrives.
//! - A value of "not available" makes its stretch unknown. Unknown stretches are reported as
//!   unknown, never as flat. What falls behind the trailing part is dropped.

use serde::{Deserialize, Serialize};

use crate::adasis::{
    altitude_raw_to_m, long_type, short_type, slope_raw_to_percent, Message, OFFSET_MODULUS,
    OFFSET_NOT_AVAILABLE, VALUE_NOT_AVAILABLE,
};

/// Reconstructor settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ReconstructorConfig {
    /// Profile kept behind the car (and start of the unwrap window), m. Must match the provider's.
    pub trailing_m: f64,
    /// A POSITION further than this from the last one resets the profile, m.
    pub max_jump_m: f64,
}

impl Default for ReconstructorConfig {
    fn default() -> Self {
        ReconstructorConfig {
            trailing_m: 150.0,
            max_jump_m: 1000.0,
        }
    }
}

/// Counters of what the reconstructor did with the stream.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct ReconstructorStats {
    pub positions: u64,
    pub slope_pieces: u64,
    pub altitude_points: u64,
    pub other_accepted: u64,
    pub rejected_before_position: u64,
    pub rejected_other_path: u64,
    pub rejected_invalid: u64,
    pub rejected_behind: u64,
    pub resets: u64,
}

/// Why a message was not used.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Rejected {
    BeforePosition,
    OtherPath,
    Invalid,
    Behind,
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct Piece {
    start: f64,
    /// None: a step, which extends to the next piece's start.
    end: Option<f64>,
    g0: f64,
    g1: f64,
    known: bool,
}

impl Piece {
    fn grade_at(&self, x: f64) -> f64 {
        match self.end {
            Some(e) if e > self.start => {
                self.g0 + (self.g1 - self.g0) * (x - self.start) / (e - self.start)
            }
            _ => self.g0,
        }
    }
}

/// Rebuilds the slope ahead from ADASIS-v2-style messages.
#[derive(Debug, Clone, Default)]
pub struct Reconstructor {
    cfg: ReconstructorConfig,
    path_index: Option<u8>,
    position_m: Option<f64>,
    pieces: Vec<Piece>,
    altitude: Vec<(f64, f64)>,
    stats: ReconstructorStats,
}

impl Reconstructor {
    pub fn new(cfg: ReconstructorConfig) -> Self {
        Reconstructor {
            cfg,
            ..Default::default()
        }
    }

    pub fn stats(&self) -> &ReconstructorStats {
        &self.stats
    }

    /// The car's position in the unwrapped path coordinate, m (None before the first POSITION).
    pub fn position_m(&self) -> Option<f64> {
        self.position_m
    }

    fn reset(&mut self) {
        self.pieces.clear();
        self.altitude.clear();
        self.stats.resets += 1;
    }

    fn unwrap(&self, offset: u16) -> Option<f64> {
        let pos = self.position_m?;
        let w = pos - self.cfg.trailing_m;
        let m = OFFSET_MODULUS as f64;
        Some(w + (offset as f64 - w).rem_euclid(m))
    }

    /// Takes one message. Never panics; returns why a message was not used.
    pub fn push(&mut self, msg: &Message) -> Result<(), Rejected> {
        let r = self.push_inner(msg);
        match r {
            Err(Rejected::BeforePosition) => self.stats.rejected_before_position += 1,
            Err(Rejected::OtherPath) => self.stats.rejected_other_path += 1,
            Err(Rejected::Invalid) => self.stats.rejected_invalid += 1,
            Err(Rejected::Behind) => self.stats.rejected_behind += 1,
            Ok(()) => {}
        }
        r
    }

    fn check_path(&self, path_index: u8) -> Result<(), Rejected> {
        match (self.position_m, self.path_index) {
            (None, _) => Err(Rejected::BeforePosition),
            (_, Some(p)) if p != path_index => Err(Rejected::OtherPath),
            _ => Ok(()),
        }
    }

    fn push_inner(&mut self, msg: &Message) -> Result<(), Rejected> {
        match *msg {
            Message::Position(p) => {
                if p.offset == OFFSET_NOT_AVAILABLE {
                    return Err(Rejected::Invalid);
                }
                self.stats.positions += 1;
                if self.path_index != Some(p.path_index) {
                    if self.path_index.is_some() {
                        self.reset();
                    }
                    self.path_index = Some(p.path_index);
                    self.position_m = Some(p.offset as f64);
                    return Ok(());
                }
                let prev = self.position_m.unwrap_or(p.offset as f64);
                let new = self.unwrap(p.offset).unwrap_or(p.offset as f64);
                if (new - prev).abs() > self.cfg.max_jump_m {
                    self.reset();
                }
                self.position_m = Some(new);
                let keep_from = new - self.cfg.trailing_m;
                let mut drop = 0;
                while drop < self.pieces.len() {
                    let end = match self.pieces[drop].end {
                        Some(e) => e,
                        None => self.pieces.get(drop + 1).map_or(f64::INFINITY, |n| n.start),
                    };
                    if end > keep_from {
                        break;
                    }
                    drop += 1;
                }
                self.pieces.drain(..drop);
                let a = self.altitude.partition_point(|&(x, _)| x < keep_from);
                self.altitude.drain(..a);
                Ok(())
            }
            Message::ProfileShort(s) => {
                self.check_path(s.path_index)?;
                if s.offset == OFFSET_NOT_AVAILABLE {
                    return Err(Rejected::Invalid);
                }
                let start = self.unwrap(s.offset).ok_or(Rejected::BeforePosition)?;
                let keep_from = self.position_m.unwrap_or(start) - self.cfg.trailing_m;
                let g0 = slope_raw_to_percent(s.value0).map(|p| p / 100.0);
                match s.profile_type {
                    short_type::SLOPE_LINEAR => {
                        if s.distance1 == 0 || s.distance1 >= VALUE_NOT_AVAILABLE {
                            return Err(Rejected::Invalid);
                        }
                        let end = start + s.distance1 as f64;
                        if end <= keep_from {
                            return Err(Rejected::Behind);
                        }
                        let g1 = slope_raw_to_percent(s.value1).map(|p| p / 100.0);
                        let known = g0.is_some() && g1.is_some();
                        self.insert(Piece {
                            start,
                            end: Some(end),
                            g0: g0.unwrap_or(0.0),
                            g1: g1.unwrap_or(0.0),
                            known,
                        });
                    }
                    short_type::SLOPE_STEP => {
                        if start < keep_from {
                            return Err(Rejected::Behind);
                        }
                        self.insert(Piece {
                            start,
                            end: None,
                            g0: g0.unwrap_or(0.0),
                            g1: g0.unwrap_or(0.0),
                            known: g0.is_some(),
                        });
                    }
                    // Curvature and other short profiles are passed through, not used here.
                    _ => {
                        self.stats.other_accepted += 1;
                        return Ok(());
                    }
                }
                self.stats.slope_pieces += 1;
                Ok(())
            }
            Message::ProfileLong(l) => {
                self.check_path(l.path_index)?;
                if l.offset == OFFSET_NOT_AVAILABLE {
                    return Err(Rejected::Invalid);
                }
                if l.profile_type == long_type::ALTITUDE {
                    let x = self.unwrap(l.offset).ok_or(Rejected::BeforePosition)?;
                    let Some(alt) = altitude_raw_to_m(l.value) else {
                        return Err(Rejected::Invalid);
                    };
                    let i = self.altitude.partition_point(|&(p, _)| p < x);
                    if self.altitude.get(i).is_some_and(|&(p, _)| p == x) {
                        self.altitude[i].1 = alt;
                    } else {
                        self.altitude.insert(i, (x, alt));
                    }
                    self.stats.altitude_points += 1;
                } else {
                    self.stats.other_accepted += 1;
                }
                Ok(())
            }
            Message::MetaData(_) => {
                self.stats.other_accepted += 1;
                Ok(())
            }
        }
    }

    /// Inserts a piece, replacing whatever it overlaps.
    fn insert(&mut self, p: Piece) {
        if let Some(e) = p.end {
            // Common cases first: appending past the last piece, or replacing an identical span.
            match self.pieces.last() {
                None => {
                    self.pieces.push(p);
                    return;
                }
                Some(last) if last.end.is_some_and(|le| le <= p.start) && last.start < p.start => {
                    self.pieces.push(p);
                    return;
                }
                _ => {}
            }
            let i = self.pieces.partition_point(|q| q.start < p.start);
            if self
                .pieces
                .get(i)
                .is_some_and(|q| q.start == p.start && q.end == Some(e))
            {
                self.pieces[i] = p;
                return;
            }
        }
        match p.end {
            Some(e) => {
                let mut out: Vec<Piece> = Vec::with_capacity(self.pieces.len() + 2);
                for q in self.pieces.drain(..) {
                    match q.end {
                        None if q.start >= p.start && q.start < e => {} // step inside: superseded
                        None => out.push(q),
                        Some(qe) if qe <= p.start || q.start >= e => out.push(q),
                        Some(qe) => {
                            if q.start < p.start {
                                out.push(Piece {
                                    end: Some(p.start),
                                    g1: q.grade_at(p.start),
                                    ..q
                                });
                            }
                            if qe > e {
                                out.push(Piece {
                                    start: e,
                                    g0: q.grade_at(e),
                                    ..q
                                });
                            }
                        }
                    }
                }
                self.pieces = out;
            }
            None => {
                self.pieces.retain(|q| q.start != p.start);
                if let Some(q) = self
                    .pieces
                    .iter_mut()
                    .find(|q| q.start < p.start && q.end.is_some_and(|e| e > p.start))
                {
                    q.g1 = q.grade_at(p.start);
                    q.end = Some(p.start);
                }
            }
        }
        let i = self.pieces.partition_point(|q| q.start < p.start);
        self.pieces.insert(i, p);
    }

    /// The interval [a, b) covered by piece i, if its extent is known.
    fn extent(&self, i: usize) -> Option<(f64, f64)> {
        let p = &self.pieces[i];
        match p.end {
            Some(e) => Some((p.start, e)),
            None => self.pieces.get(i + 1).map(|n| (p.start, n.start)),
        }
    }

    /// Mean grade (rise/run) of each of `count` segments of `length_m` ahead of the car, None where
    /// any part of a segment is unknown. Clears and fills `out`.
    pub fn segments_ahead(&self, length_m: f64, count: usize, out: &mut Vec<Option<f64>>) {
        out.clear();
        let Some(pos) = self.position_m else {
            out.resize(count, None);
            return;
        };
        let mut first = self
            .pieces
            .partition_point(|q| q.start <= pos)
            .saturating_sub(1);
        for k in 0..count {
            let x0 = pos + k as f64 * length_m;
            let x1 = x0 + length_m;
            let (mut covered, mut integral, mut unknown) = (0.0, 0.0, false);
            let mut j = first;
            while j < self.pieces.len() {
                let Some((a, b)) = self.extent(j) else { break };
                if a >= x1 {
                    break;
                }
                if b <= x0 {
                    j += 1;
                    first = j;
                    continue;
                }
                let (p, q) = (a.max(x0), b.min(x1));
                let piece = &self.pieces[j];
                if !piece.known {
                    unknown = true;
                }
                let mid = 0.5 * (p + q);
                let g = if piece.end.is_some() {
                    piece.grade_at(mid)
                } else {
                    piece.g0
                };
                integral += g * (q - p);
                covered += q - p;
                if b >= x1 {
                    break;
                }
                j += 1;
            }
            out.push(if !unknown && covered >= length_m - 1e-6 {
                Some(integral / length_m)
            } else {
                None
            });
        }
    }

    /// Length of the known profile ahead of the car without a gap or unknown value, m.
    pub fn known_ahead_m(&self) -> f64 {
        let Some(pos) = self.position_m else {
            return 0.0;
        };
        let mut cursor = pos;
        let start = self
            .pieces
            .partition_point(|q| q.start <= pos)
            .saturating_sub(1);
        for i in start..self.pieces.len() {
            let Some((a, b)) = self.extent(i) else { break };
            if b <= cursor {
                continue;
            }
            if a > cursor + 1e-6 || !self.pieces[i].known {
                break;
            }
            cursor = b;
        }
        cursor - pos
    }

    /// Altitude at a distance ahead of the car, m, interpolated between received points.
    pub fn altitude_ahead_m(&self, ahead_m: f64) -> Option<f64> {
        let x = self.position_m? + ahead_m;
        let i = self.altitude.partition_point(|&(p, _)| p <= x);
        if i == 0 || i == self.altitude.len() {
            return self
                .altitude
                .get(i.min(self.altitude.len().saturating_sub(1)))
                .filter(|&&(p, _)| (p - x).abs() < 1e-6)
                .map(|&(_, a)| a);
        }
        let (x0, a0) = self.altitude[i - 1];
        let (x1, a1) = self.altitude[i];
        Some(a0 + (a1 - a0) * (x - x0) / (x1 - x0))
    }
}

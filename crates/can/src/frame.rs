//! One CAN or CAN FD data frame.

/// Largest payload (CAN FD), bytes.
pub const MAX_DATA: usize = 64;
/// Largest standard (11-bit) identifier.
pub const MAX_STANDARD_ID: u32 = 0x7FF;
/// Largest extended (29-bit) identifier.
pub const MAX_EXTENDED_ID: u32 = 0x1FFF_FFFF;

/// A data frame: identifier, whether it is extended (29-bit), payload (0–8 bytes, or up to 64
/// for CAN FD) and whether it is a CAN FD frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Frame {
    pub id: u32,
    pub extended: bool,
    pub fd: bool,
    len: u8,
    data: [u8; MAX_DATA],
}

impl Frame {
    /// A frame; `None` if the identifier does not fit its kind or the payload is too long.
    pub fn new(id: u32, extended: bool, fd: bool, data: &[u8]) -> Option<Frame> {
        let max_id = if extended {
            MAX_EXTENDED_ID
        } else {
            MAX_STANDARD_ID
        };
        let max_len = if fd { MAX_DATA } else { 8 };
        if id > max_id || data.len() > max_len {
            return None;
        }
        let mut d = [0u8; MAX_DATA];
        d[..data.len()].copy_from_slice(data);
        Some(Frame {
            id,
            extended,
            fd,
            len: data.len() as u8,
            data: d,
        })
    }

    /// A classic data frame with a standard or extended identifier (extended above 0x7FF).
    pub fn classic(id: u32, data: &[u8]) -> Option<Frame> {
        Frame::new(id, id > MAX_STANDARD_ID, false, data)
    }

    pub fn data(&self) -> &[u8] {
        &self.data[..self.len as usize]
    }

    /// The payload as the 8 bytes of a classic frame, if it has exactly 8.
    pub fn data8(&self) -> Option<[u8; 8]> {
        self.data().try_into().ok()
    }
}

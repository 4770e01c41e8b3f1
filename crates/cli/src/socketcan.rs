//! `hevmpc run --can-if can0`: the loop on a SocketCAN interface (cargo feature `socketcan`).
//! Each received frame goes through the same path as a candump -L line (stamped with the
//! kernel's receive time); each command is sent as frames of the DBC.

use crate::live::Live;
use crate::live_can::{CanBridge, Sink};

#[cfg(feature = "socketcan")]
pub fn run(
    iface: &str,
    live: &mut Live,
    out: &mut Sink,
    bridge: &mut CanBridge,
) -> anyhow::Result<()> {
    use anyhow::Context;
    use socketcan::{CanSocket, EmbeddedFrame, Frame as _, Socket};

    let rx = CanSocket::open(iface).with_context(|| format!("--can-if {iface}: cannot open"))?;
    let tx = CanSocket::open(iface).with_context(|| format!("--can-if {iface}: cannot open"))?;
    bridge.send_frames_to(Box::new(move |f: &canbus::Frame| {
        let raw = if f.extended {
            f.id | libc_eff_flag()
        } else {
            f.id
        };
        let frame = socketcan::CanFrame::from_raw_id(raw, f.data()).ok_or_else(|| {
            std::io::Error::new(std::io::ErrorKind::InvalidInput, "not a classic CAN frame")
        })?;
        tx.write_frame(&frame)
    }));
    eprintln!("listening on {iface}");
    loop {
        let (frame, at) = match rx.read_frame_with_timestamp() {
            Ok(x) => x,
            Err(e) => {
                eprintln!("warning: --can-if {iface}: {e}; ending the run");
                return Ok(());
            }
        };
        if frame.is_error_frame() || frame.is_remote_frame() {
            bridge.stats.other_frames += 1;
            continue;
        }
        let t = at
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_secs_f64())
            .unwrap_or(0.0);
        let Some(f) = canbus::Frame::new(
            frame.raw_id() & 0x1FFF_FFFF,
            frame.is_extended(),
            false,
            frame.data(),
        ) else {
            bridge.stats.other_frames += 1;
            continue;
        };
        live.can_line(&canbus::format_line(t, iface, &f), out, bridge)?;
    }
}

/// CAN_EFF_FLAG: the identifier is extended (29 bits).
#[cfg(feature = "socketcan")]
fn libc_eff_flag() -> u32 {
    0x8000_0000
}

#[cfg(not(feature = "socketcan"))]
pub fn run(iface: &str, _: &mut Live, _: &mut Sink, _: &mut CanBridge) -> anyhow::Result<()> {
    anyhow::bail!(
        "--can-if {iface}: this hevmpc was built without SocketCAN; rebuild with `cargo build --release -p hevmpc --features socketcan`"
    )
}

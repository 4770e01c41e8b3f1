//! `hevmpc run`: the deployable loop on stdin or UDP (wire format in [`crate::live`]).

use anyhow::{bail, Context};
use ems::supervisor::{Supervisor, Targets};
use recording::route::LIVE_SOURCE_PREFIX;
use recording::{LiveRecorder, RouteRecording};

use crate::args::LiveArgs;
use crate::live::{read_bounded_line, Live};
use crate::settings::{self, percent};

pub fn run(a: &LiveArgs) -> anyhow::Result<()> {
    let (mut vehicle, rb) = settings::model(&a.model)?;
    if let Some(m) = a.soc_min {
        vehicle = vehicle.with_soc_window(percent("soc-min", m)?, vehicle.battery().soc_max)?;
    }
    let (targets, rec_len) = match (&a.speed_from, a.set_speed) {
        (Some(p), None) => {
            let (rec, _) = RouteRecording::read(p, false)?;
            (
                Targets::Profile {
                    target_mps: rec.speed.target_mps.clone(),
                    dwell_s: rec.speed.dwell_s.clone(),
                    max_mps: rec.speed.max_mps,
                    coast: rec.speed.coast,
                },
                Some(rec.route.segment_length_m()),
            )
        }
        (None, Some(v)) if v.is_finite() && v > 0.0 && v <= 250.0 => {
            (Targets::Constant(v / 3.6), None)
        }
        (None, Some(v)) => bail!("--set-speed {v}: must be in (0, 250] km/h"),
        _ => bail!("give --speed-from ROUTE.mcap or --set-speed KMH"),
    };
    let l = a.segment_length.or(rec_len).unwrap_or(50.0);
    let soc_target = a.soc_target.map(|v| percent("soc-target", v)).transpose()?;
    if !(l.is_finite() && l > 0.0) {
        bail!("--segment-length {l}: must be a positive length in m");
    }
    let recorder = match &a.record {
        Some(path) => {
            let (max_mps, coast) = targets.limits();
            let source = match &a.udp {
                Some(addr) => format!("{LIVE_SOURCE_PREFIX}, UDP {addr}"),
                None => format!("{LIVE_SOURCE_PREFIX}, stdin"),
            };
            Some(LiveRecorder::create(path, l, max_mps, coast, source)?)
        }
        None => None,
    };
    let abc = settings::abc_config(&a.abc, None);
    let mut live = Live::new(Supervisor::new(&vehicle, rb, targets, l, abc, soc_target));
    if let Some(r) = recorder {
        live = live.with_recorder(r);
    }
    let stdout = std::io::stdout();
    let mut out = stdout.lock();
    match &a.udp {
        None => {
            let stdin = std::io::stdin();
            let mut input = stdin.lock();
            let mut buf = Vec::new();
            loop {
                match read_bounded_line(&mut input, &mut buf) {
                    Ok(None) => break,
                    Ok(Some(cut)) => {
                        if !live.line_bytes(&buf, cut, &mut out)? {
                            break;
                        }
                    }
                    Err(e) => {
                        eprintln!("warning: stdin: {e}; ending the run as at the end of input");
                        break;
                    }
                }
            }
        }
        Some(addr) => {
            let sock = std::net::UdpSocket::bind(addr)
                .with_context(|| format!("--udp {addr}: cannot bind"))?;
            eprintln!("listening on {}", sock.local_addr()?);
            let mut buf = vec![0u8; 65536];
            'recv: loop {
                let (n, _) = sock.recv_from(&mut buf)?;
                for line in buf[..n].split(|&b| b == b'\n') {
                    if !live.line_bytes(line, false, &mut out)? {
                        break 'recv;
                    }
                }
            }
        }
    }
    eprintln!("stats: {}", serde_json::to_string(&live.stats())?);
    if let Some((path, n)) = live.finish()? {
        eprintln!("recorded {n} segments to {}", path.display());
    }
    Ok(())
}

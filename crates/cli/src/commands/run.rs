//! `hevmpc run`: the deployable loop on stdin or UDP (wire format in [`crate::live`]).

use anyhow::{bail, Context};
use ems::supervisor::{Supervisor, Targets};
use recording::route::LIVE_SOURCE_PREFIX;
use recording::{LiveRecorder, RouteRecording};

use crate::args::LiveArgs;
use crate::live::{read_bounded_line, Live};
use crate::live_can::{self, CanBridge, Sink};
use crate::settings::{self, percent};

pub fn run(a: &LiveArgs) -> anyhow::Result<()> {
    // Before any worker thread starts: they inherit the CPUs and the priority.
    let pinned = crate::scheduling::apply(&a.scheduling)?;
    settings::set_threads(a.threads.or(pinned))?;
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
            let source = match (&a.udp, &a.can.can_in, &a.can.can_if) {
                (Some(addr), _, _) => format!("{LIVE_SOURCE_PREFIX}, UDP {addr}"),
                (_, Some(f), _) => format!("{LIVE_SOURCE_PREFIX}, CAN log {f}"),
                (_, _, Some(i)) => format!("{LIVE_SOURCE_PREFIX}, SocketCAN {i}"),
                _ => format!("{LIVE_SOURCE_PREFIX}, stdin"),
            };
            Some(LiveRecorder::create(path, l, max_mps, coast, source)?)
        }
        None => None,
    };
    let abc = settings::abc_config(&a.abc, None)?;
    let mut live = Live::new(Supervisor::new(&vehicle, rb, targets, l, abc, soc_target));
    if let Some(r) = recorder {
        live = live.with_recorder(r);
    }
    // JSON commands: stdout, unless --commands says where, or --can-out takes stdout.
    let c = &a.can;
    let can_mode = c.can_in.is_some() || c.can_if.is_some();
    if !can_mode && (c.can_out.is_some() || c.dbc.is_some() || !c.adasis_id.is_empty()) {
        bail!("--can-out, --dbc and --adasis-id work with --can-in or --can-if");
    }
    let mut out = match (&c.commands, c.can_out.as_deref()) {
        (Some(p), _) => Sink::File(live_can::PartialFile::create(p)?),
        (None, Some("-")) => Sink::Null,
        (None, _) => Sink::Stdout(std::io::stdout()),
    };
    let mut bridge = if can_mode {
        let db = live_can::database(c.dbc.as_deref())?;
        let can_out = c.can_out.as_deref().map(Sink::open).transpose()?;
        Some(CanBridge::new(
            &db,
            live_can::parse_ids(&c.adasis_id)?,
            can_out,
            c.can_out_iface.clone(),
        )?)
    } else {
        None
    };
    // The loop runs on a worker of the pool, so that each replan's parallel work starts from
    // the worker's own queue (ems::on_pool_worker).
    ems::on_pool_worker(|| drive(a, &mut live, &mut out, bridge.as_mut()))?;
    eprintln!(
        "stats: {}",
        serde_json::to_string(&live.stats(bridge.as_ref()))?
    );
    if let Some(p) = out.finish()? {
        eprintln!("commands written to {}", p.display());
    }
    if let Some(p) = bridge.map(CanBridge::finish).transpose()?.flatten() {
        eprintln!("CAN commands written to {}", p.display());
    }
    if let Some((path, n)) = live.finish()? {
        eprintln!("recorded {n} segments to {}", path.display());
    }
    Ok(())
}

/// Feeds the input that `a` names to the loop until it ends.
fn drive(
    a: &LiveArgs,
    live: &mut Live,
    out: &mut Sink,
    bridge: Option<&mut CanBridge>,
) -> anyhow::Result<()> {
    let c = &a.can;
    match (&a.udp, &c.can_in, &c.can_if, bridge) {
        (_, Some(input), _, Some(bridge)) => {
            let stdin = std::io::stdin();
            let mut reader: Box<dyn std::io::BufRead> = if input == "-" {
                Box::new(stdin.lock())
            } else {
                let f = std::fs::File::open(input)
                    .with_context(|| format!("--can-in {input}: cannot open"))?;
                Box::new(std::io::BufReader::new(f))
            };
            let mut buf = Vec::new();
            loop {
                match read_bounded_line(&mut reader, &mut buf) {
                    Ok(None) => break,
                    Ok(Some(cut)) => {
                        let text = if cut {
                            None
                        } else {
                            std::str::from_utf8(&buf).ok()
                        };
                        match text {
                            Some(t) => live.can_line(t, out, bridge)?,
                            None => {
                                live.line_bytes(&buf, cut, out)?;
                            }
                        }
                    }
                    Err(e) => {
                        eprintln!(
                            "warning: --can-in {input}: {e}; ending the run as at the end of input"
                        );
                        break;
                    }
                }
            }
        }
        (_, _, Some(iface), Some(bridge)) => crate::socketcan::run(iface, live, out, bridge)?,
        (None, None, None, _) => {
            let stdin = std::io::stdin();
            let mut input = stdin.lock();
            let mut buf = Vec::new();
            loop {
                match read_bounded_line(&mut input, &mut buf) {
                    Ok(None) => break,
                    Ok(Some(cut)) => {
                        if !live.line_bytes(&buf, cut, out)? {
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
        (Some(addr), _, _, _) => {
            let sock = std::net::UdpSocket::bind(addr)
                .with_context(|| format!("--udp {addr}: cannot bind"))?;
            eprintln!("listening on {}", sock.local_addr()?);
            let mut buf = vec![0u8; 65536];
            'recv: loop {
                let (n, _) = sock.recv_from(&mut buf)?;
                for line in buf[..n].split(|&b| b == b'\n') {
                    if !live.line_bytes(line, false, out)? {
                        break 'recv;
                    }
                }
            }
        }
        _ => unreachable!("clap keeps the inputs apart"),
    }
    Ok(())
}

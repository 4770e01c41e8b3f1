//! `hevmpc run --cpus LIST --rt-priority N`: where and how urgently the live loop runs. Both are
//! applied to the calling thread before the worker pool starts, and every thread started later
//! inherits them (Linux threads inherit affinity and scheduling policy from their creator).

use anyhow::{bail, Context};

use crate::args::SchedulingArgs;

/// Applies `--cpus` and `--rt-priority` to this thread (call it before the worker pool
/// starts); returns how many CPUs the loop was pinned to, if it was.
pub fn apply(a: &SchedulingArgs) -> anyhow::Result<Option<usize>> {
    let pinned = a.cpus.as_deref().map(pin_to_cpus).transpose()?;
    if let Some(p) = a.rt_priority {
        set_rt_priority(p)?;
    }
    Ok(pinned.map(|c| c.len()))
}

/// Most CPUs a `--cpus` list may name (the affinity mask's size).
const MAX_CPUS: usize = libc::CPU_SETSIZE as usize;

/// Parses a CPU list as `taskset -c` takes it: `2`, `2,3`, `0-3`, `0,2-3`.
pub fn parse_cpu_list(list: &str) -> anyhow::Result<Vec<usize>> {
    let bad = |why: String| anyhow::anyhow!("--cpus {list}: {why}");
    let mut cpus = Vec::new();
    for part in list.split(',').map(str::trim) {
        let (a, b) = match part.split_once('-') {
            Some((a, b)) => (a.trim(), b.trim()),
            None => (part, part),
        };
        let num = |s: &str| {
            s.parse::<usize>()
                .map_err(|_| bad(format!("{s:?} is not a CPU number")))
        };
        let (lo, hi) = (num(a)?, num(b)?);
        if lo > hi {
            return Err(bad(format!("range {part} runs backwards")));
        }
        if hi >= MAX_CPUS {
            return Err(bad(format!(
                "CPU {hi} is beyond the {MAX_CPUS} an affinity mask holds"
            )));
        }
        cpus.extend(lo..=hi);
    }
    cpus.sort_unstable();
    cpus.dedup();
    Ok(cpus)
}

/// Pins this thread (and the threads it starts afterwards) to `cpus`.
pub fn pin_to_cpus(list: &str) -> anyhow::Result<Vec<usize>> {
    let cpus = parse_cpu_list(list)?;
    // SAFETY: cpu_set_t is plain data; the CPU_* helpers index within CPU_SETSIZE (checked).
    let rc = unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        for &c in &cpus {
            libc::CPU_SET(c, &mut set);
        }
        libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set)
    };
    if rc != 0 {
        let e = std::io::Error::last_os_error();
        bail!(
            "--cpus {list}: cannot pin the loop there ({e}; are those CPUs online and in this process' cpuset?)"
        );
    }
    Ok(cpus)
}

/// Gives this thread (and the threads it starts afterwards) real-time FIFO priority `priority`
/// (1–99).
pub fn set_rt_priority(priority: i32) -> anyhow::Result<()> {
    // SAFETY: no pointers but to a local; querying the policy's bounds has no side effect.
    let (lo, hi) = unsafe {
        (
            libc::sched_get_priority_min(libc::SCHED_FIFO),
            libc::sched_get_priority_max(libc::SCHED_FIFO),
        )
    };
    if !(lo..=hi).contains(&priority) {
        bail!("--rt-priority {priority}: must be {lo} to {hi} (SCHED_FIFO)");
    }
    let param = libc::sched_param {
        sched_priority: priority,
    };
    // SAFETY: `param` outlives the call.
    let rc = unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) };
    if rc != 0 {
        let e = std::io::Error::last_os_error();
        return Err(anyhow::anyhow!(e)).context(format!(
            "--rt-priority {priority}: cannot switch to SCHED_FIFO (needs CAP_SYS_NICE, or an RLIMIT_RTPRIO of at least {priority}: `LimitRTPRIO={priority}` in a systemd unit, docs/deploy.md)"
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cpu_lists_read_as_taskset_reads_them() {
        assert_eq!(parse_cpu_list("2").unwrap(), vec![2]);
        assert_eq!(parse_cpu_list("3,2").unwrap(), vec![2, 3]);
        assert_eq!(parse_cpu_list("0-3").unwrap(), vec![0, 1, 2, 3]);
        assert_eq!(parse_cpu_list("0, 2-3,2").unwrap(), vec![0, 2, 3]);
        for bad in ["", "a", "3-1", "1-", "99999"] {
            let e = parse_cpu_list(bad).unwrap_err().to_string();
            assert!(e.starts_with(&format!("--cpus {bad}:")), "{e}");
        }
    }

    #[test]
    fn priorities_outside_fifo_range_are_refused_by_name() {
        for p in [0, 100, -5] {
            let e = set_rt_priority(p).unwrap_err().to_string();
            assert!(e.contains(&format!("--rt-priority {p}: must be")), "{e}");
        }
    }
}

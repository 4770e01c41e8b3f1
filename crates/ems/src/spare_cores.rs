//! Whether other processes leave a replan the cores its worker pool would share.
//!
//! A colony spread over two workers waits at the end of every iteration for the slower one. When
//! another process takes one of the cores, the scheduler keeps setting one worker aside for a
//! time slice, so nearly every iteration waits for it: on the 2-core machine `hevmpc bench`'s
//! replan p99 with the other core busy was 11–32 ms over the pool, 7–14 ms with this monitor
//! (docs/performance.md). The monitor measures, between replans, how much of this process's CPUs
//! other processes took (busy time in `/proc/stat` less this process's own CPU time), and says
//! to plan on one thread while what they leave is less than one and a half cores: not enough
//! for two workers to have a core each. A machine with two spare cores or more keeps the pool
//! (a worker sharing its core still makes a replan wait there; `--cpus` is the remedy). Results
//! do not depend on it: the colony finds the same plan on one thread as on many.
//!
//! Linux only; elsewhere (or when `/proc/stat` cannot be read) nothing is known and the pool
//! is used. No allocation: the file is read into a buffer on the stack.

use std::time::Instant;

/// Cores left by others below which a replan runs on one thread.
pub const SERIAL_BELOW_SPARE_CORES: f64 = 1.5;
/// Cores left by others above which replans spread over the pool again (hysteresis: the
/// measurement's resolution is a clock tick per CPU over the window).
pub const PARALLEL_ABOVE_SPARE_CORES: f64 = 1.75;
/// Shortest window the load is measured over, s (10 ticks of a 100 Hz clock on one CPU).
pub const MIN_WINDOW_S: f64 = 0.1;

/// Decides, replan by replan, whether to spread over the pool (see the module doc).
#[derive(Debug, Clone)]
pub struct SpareCores {
    last: Option<Sample>,
    parallel: bool,
    /// The cores others left over the last window (None: not measured yet).
    spare_cores: Option<f64>,
}

impl Default for SpareCores {
    fn default() -> Self {
        SpareCores {
            last: None,
            parallel: true,
            spare_cores: None,
        }
    }
}

/// CPU time counters at one instant.
#[derive(Debug, Clone, Copy)]
struct Sample {
    at: Instant,
    /// Busy time of the CPUs this thread may run on, s (every process's).
    busy_s: f64,
    /// This process's CPU time, s.
    own_s: f64,
    /// The CPUs counted in `busy_s`.
    cpus: usize,
}

impl SpareCores {
    /// Whether the replan about to start should spread over the pool. Measures when at least
    /// [`MIN_WINDOW_S`] has passed since the last measurement; keeps the last answer otherwise.
    pub fn parallel(&mut self) -> bool {
        // Within the window nothing is read: replans come every few ms in a replay.
        let last = self.last;
        if last.is_some_and(|l| l.at.elapsed().as_secs_f64() < MIN_WINDOW_S) {
            return self.parallel;
        }
        let Some(now) = sample() else {
            return self.parallel;
        };
        if let Some(last) = last {
            let wall_s = now.at.duration_since(last.at).as_secs_f64();
            let spare = now.cpus as f64 - others_cores(&last, &now, wall_s);
            self.parallel = next_parallel(self.parallel, spare);
            self.spare_cores = Some(spare);
        }
        self.last = Some(now);
        self.parallel
    }

    /// What [`Self::parallel`] answered last (true before it was asked).
    pub fn last_answer(&self) -> bool {
        self.parallel
    }

    /// The cores of this thread's CPUs other processes left over the last window.
    pub fn spare_cores(&self) -> Option<f64> {
        self.spare_cores
    }
}

/// The others' load between two samples `wall_s` apart, cores (never negative: the clock
/// ticks of `/proc/stat` and the process's finer CPU time round apart).
fn others_cores(a: &Sample, b: &Sample, wall_s: f64) -> f64 {
    (((b.busy_s - a.busy_s) - (b.own_s - a.own_s)) / wall_s).max(0.0)
}

/// The pool's use after a window in which others left `spare` cores.
fn next_parallel(parallel: bool, spare: f64) -> bool {
    if parallel {
        spare >= SERIAL_BELOW_SPARE_CORES
    } else {
        spare > PARALLEL_ABOVE_SPARE_CORES
    }
}

#[cfg(target_os = "linux")]
fn sample() -> Option<Sample> {
    use std::io::Read;
    let at = Instant::now();
    let mut buf = [0u8; 16 * 1024];
    let mut f = std::fs::File::open("/proc/stat").ok()?;
    let mut len = 0;
    while len < buf.len() {
        match f.read(&mut buf[len..]).ok()? {
            0 => break,
            n => len += n,
        }
    }
    // SAFETY: plain libc calls on zeroed out-structures of the right type.
    let (mask, tick_hz, usage) = unsafe {
        let mut mask: libc::cpu_set_t = std::mem::zeroed();
        if libc::sched_getaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &mut mask) != 0 {
            return None;
        }
        let mut usage: libc::rusage = std::mem::zeroed();
        if libc::getrusage(libc::RUSAGE_SELF, &mut usage) != 0 {
            return None;
        }
        (mask, libc::sysconf(libc::_SC_CLK_TCK), usage)
    };
    if tick_hz <= 0 {
        return None;
    }
    let allowed =
        |cpu: usize| cpu < libc::CPU_SETSIZE as usize && unsafe { libc::CPU_ISSET(cpu, &mask) };
    let (busy_ticks, cpus) = busy_ticks(&buf[..len], allowed)?;
    let secs = |t: libc::timeval| t.tv_sec as f64 + t.tv_usec as f64 * 1e-6;
    Some(Sample {
        at,
        busy_s: busy_ticks as f64 / tick_hz as f64,
        own_s: secs(usage.ru_utime) + secs(usage.ru_stime),
        cpus,
    })
}

#[cfg(not(target_os = "linux"))]
fn sample() -> Option<Sample> {
    None
}

/// Busy clock ticks (all but idle and iowait) summed over the `cpuN` lines of a `/proc/stat`
/// text whose N `allowed` accepts (online CPUs: an offline one has no line), and how many
/// they are; None when no such line is complete in `stat`.
fn busy_ticks(stat: &[u8], allowed: impl Fn(usize) -> bool) -> Option<(u64, usize)> {
    let mut total = 0u64;
    let mut cpus = 0usize;
    // A line cut by the buffer's end has no newline: it is left out.
    let complete = &stat[..stat.iter().rposition(|&b| b == b'\n').map_or(0, |i| i + 1)];
    for line in complete.split(|&b| b == b'\n') {
        let Some(rest) = line.strip_prefix(b"cpu") else {
            if cpus > 0 {
                break;
            }
            continue;
        };
        // The aggregate line `cpu  …` has no number.
        if rest.first() == Some(&b' ') {
            continue;
        }
        let mut fields = rest.split(|&b| b == b' ').filter(|f| !f.is_empty());
        let Some(cpu) = fields.next().and_then(parse_u64) else {
            continue;
        };
        if !allowed(cpu as usize) {
            continue;
        }
        // user nice system idle iowait irq softirq steal (guest time is within user).
        let mut t = [0u64; 8];
        for slot in &mut t {
            *slot = fields.next().and_then(parse_u64)?;
        }
        total += t[0] + t[1] + t[2] + t[5] + t[6] + t[7];
        cpus += 1;
    }
    (cpus > 0).then_some((total, cpus))
}

fn parse_u64(s: &[u8]) -> Option<u64> {
    if s.is_empty() || !s.iter().all(u8::is_ascii_digit) {
        return None;
    }
    s.iter().try_fold(0u64, |n, &d| {
        n.checked_mul(10)?.checked_add(u64::from(d - b'0'))
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    const STAT: &[u8] = b"cpu  11174659 21944 439975 3121519 52809 0 18040 32004 0 0\n\
cpu0 5124432 10929 207957 2044821 16743 0 6045 15982 0 0\n\
cpu1 6050227 11014 232017 1076697 36066 0 11995 16021 0 0\n\
intr 47446570 0 0 0\n";

    #[test]
    fn busy_ticks_sum_the_allowed_cpus_but_idle_and_iowait() {
        let cpu0 = 5124432 + 10929 + 207957 + 6045 + 15982;
        let cpu1 = 6050227 + 11014 + 232017 + 11995 + 16021;
        assert_eq!(busy_ticks(STAT, |_| true), Some((cpu0 + cpu1, 2)));
        assert_eq!(busy_ticks(STAT, |c| c == 1), Some((cpu1, 1)));
        assert_eq!(busy_ticks(STAT, |c| c == 7), None);
    }

    #[test]
    fn a_line_cut_by_the_buffer_or_garbled_is_not_read() {
        let cut = &STAT[..STAT.len() - 40];
        let cpu0 = 5124432 + 10929 + 207957 + 6045 + 15982;
        assert_eq!(busy_ticks(cut, |_| true), Some((cpu0, 1)));
        assert_eq!(busy_ticks(b"cpu0 1 2 x 4 5 6 7 8\n", |_| true), None);
        assert_eq!(busy_ticks(b"", |_| true), None);
    }

    #[test]
    fn fewer_than_one_and_a_half_spare_cores_send_replans_to_one_thread() {
        // Two cores, others taking 0.4 / 0.5 of one; back once they take less than a quarter.
        assert!(next_parallel(true, 1.6));
        assert!(!next_parallel(true, 1.49));
        assert!(!next_parallel(false, 1.7));
        assert!(next_parallel(false, 1.8));
        // Sixty-four cores with one taken keep the pool.
        assert!(next_parallel(true, 63.0));
    }

    #[cfg(target_os = "linux")]
    #[test]
    fn this_machine_can_be_measured() {
        let a = sample().expect("/proc/stat and getrusage");
        std::thread::sleep(std::time::Duration::from_millis(120));
        let b = sample().unwrap();
        let wall = b.at.duration_since(a.at).as_secs_f64();
        let others = others_cores(&a, &b, wall);
        assert!(others.is_finite() && others >= 0.0);
        assert!(b.own_s >= a.own_s && b.busy_s >= a.busy_s);
    }
}

//! The real-time mode of a serving or stepping thread (`railtrack serve --realtime`,
//! `railtrack vehicle --realtime`): lock the process's memory (`mlockall`, current and future
//! pages), prefault the stack, pin the calling thread to one core and run it under
//! `SCHED_FIFO`. Each step that the host refuses is reported with the reason, and the thread runs
//! on without it. Nothing here changes a result: only when and where the same code runs.

/// What [`enter`] is asked for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RealtimeOptions {
    /// The core to pin to (`None`: the last core the process may use for a server, the first
    /// for a client, so that the two sides of a lockstep pair do not share one core).
    pub cpu: Option<usize>,
    /// Whether this is the serving side (its default core is the last one).
    pub server: bool,
    /// The `SCHED_FIFO` priority, 1–99.
    pub priority: i32,
}

/// Default `SCHED_FIFO` priority (`--priority`): above the kernel's threaded interrupt
/// handlers' 50, below its watchdogs' 99.
pub const DEFAULT_PRIORITY: i32 = 80;

/// Stack prefaulted by [`enter`], bytes.
pub const PREFAULT_STACK_BYTES: usize = 256 * 1024;

/// What [`enter`] did: each step's outcome (`Err`: what the host refused and why).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RealtimeReport {
    /// `mlockall(MCL_CURRENT | MCL_FUTURE)`.
    pub locked: Result<(), String>,
    /// The core the thread is pinned to.
    pub pinned: Result<usize, String>,
    /// The `SCHED_FIFO` priority it runs at.
    pub fifo: Result<i32, String>,
}

impl RealtimeReport {
    /// One line per refused step, saying what was refused and why.
    #[must_use]
    pub fn warnings(&self) -> Vec<String> {
        let mut w = Vec::new();
        if let Err(e) = &self.locked {
            w.push(format!("--realtime: memory not locked: {e}"));
        }
        if let Err(e) = &self.pinned {
            w.push(format!("--realtime: thread not pinned: {e}"));
        }
        if let Err(e) = &self.fifo {
            w.push(format!("--realtime: not under SCHED_FIFO: {e}"));
        }
        w
    }

    /// What holds, in one line.
    #[must_use]
    pub fn summary(&self) -> String {
        let yes_no = |ok: bool| if ok { "yes" } else { "refused" };
        format!(
            "real time: memory locked {}, pinned to {}, SCHED_FIFO {}",
            yes_no(self.locked.is_ok()),
            self.pinned
                .as_ref()
                .map_or_else(|_| "no core".to_string(), |c| format!("core {c}")),
            self.fifo
                .as_ref()
                .map_or_else(|_| "refused".to_string(), |p| format!("priority {p}")),
        )
    }
}

/// The cores this process may run on.
#[must_use]
pub fn allowed_cpus() -> Vec<usize> {
    // SAFETY: a zeroed cpu_set_t is the empty set; sched_getaffinity fills it.
    unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        if libc::sched_getaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &mut set) != 0 {
            return Vec::new();
        }
        (0..libc::CPU_SETSIZE as usize)
            .filter(|&c| libc::CPU_ISSET(c, &set))
            .collect()
    }
}

/// How [`check`]'s messages name the options: as the command line's flags (`--cpu 7`) or as
/// the arguments of the C and Python calls (`cpu = 7`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Naming {
    /// `--cpu N`, `--priority P`.
    Flags,
    /// `cpu = N`, `priority = P`.
    Arguments,
}

impl Naming {
    fn name(self, what: &str, value: impl std::fmt::Display) -> String {
        match self {
            Self::Flags => format!("--{what} {value}"),
            Self::Arguments => format!("{what} = {value}"),
        }
    }
}

/// Checks the options before anything runs: a core the process may use and a priority in the
/// range `SCHED_FIFO` has. The message names the option (as `naming` says), the value and the
/// range.
///
/// # Errors
/// As described.
pub fn check(opts: &RealtimeOptions, naming: Naming) -> Result<(), String> {
    // SAFETY: no preconditions.
    let (lo, hi) = unsafe {
        (
            libc::sched_get_priority_min(libc::SCHED_FIFO),
            libc::sched_get_priority_max(libc::SCHED_FIFO),
        )
    };
    if !(lo..=hi).contains(&opts.priority) {
        return Err(format!(
            "{}: must be in [{lo}, {hi}] (SCHED_FIFO)",
            naming.name("priority", opts.priority)
        ));
    }
    if let Some(c) = opts.cpu {
        let cpus = allowed_cpus();
        if !cpus.contains(&c) {
            return Err(format!(
                "{}: must be one of the cores this process may use: {cpus:?}",
                naming.name("cpu", c)
            ));
        }
    }
    Ok(())
}

fn errno_text(what: &str) -> String {
    let e = std::io::Error::last_os_error();
    format!("{what}: {e}")
}

/// Enters the real-time mode for the calling thread (and locks the whole process's memory).
#[must_use]
pub fn enter(opts: &RealtimeOptions) -> RealtimeReport {
    // SAFETY: mlockall has no memory-safety preconditions.
    let locked = if unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) } == 0 {
        Ok(())
    } else {
        Err(errno_text(
            "mlockall (needs CAP_IPC_LOCK or an RLIMIT_MEMLOCK as large as the process, `ulimit -l`)",
        ))
    };
    prefault_stack();
    let cpus = allowed_cpus();
    let default = if opts.server {
        cpus.last()
    } else {
        cpus.first()
    };
    let cpu = opts.cpu.or_else(|| default.copied()).unwrap_or(0);
    // SAFETY: a zeroed cpu_set_t is the empty set; CPU_SET and sched_setaffinity only read and
    // write it.
    let pinned = unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        libc::CPU_SET(cpu, &mut set);
        if libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set) == 0 {
            Ok(cpu)
        } else {
            Err(errno_text(&format!("sched_setaffinity to core {cpu}")))
        }
    };
    let param = libc::sched_param {
        sched_priority: opts.priority,
    };
    // SAFETY: the parameter is a valid sched_param.
    let fifo = if unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) } == 0 {
        Ok(opts.priority)
    } else {
        Err(errno_text(
            "sched_setscheduler (needs CAP_SYS_NICE or an RLIMIT_RTPRIO ≥ the priority, `ulimit -r`)",
        ))
    };
    RealtimeReport {
        locked,
        pinned,
        fifo,
    }
}

/// Touches [`PREFAULT_STACK_BYTES`] of stack so that its pages are mapped (and, with
/// `MCL_FUTURE`, locked) before the first step.
#[inline(never)]
fn prefault_stack() {
    let mut buf = [0u8; PREFAULT_STACK_BYTES];
    for i in (0..buf.len()).step_by(4096) {
        // SAFETY: the index is in bounds; the volatile write keeps the touch.
        unsafe { std::ptr::write_volatile(buf.as_mut_ptr().add(i), 1) };
    }
    std::hint::black_box(&buf);
}

//! The C ABI (`interfaces/railtrack.h`): one opaque handle over a [`TrackHandle`], either the
//! track solved in the caller's process (**embedded**, the typed track step) or a running
//! `railtrack serve` (**client**, over iceoryx2 or zenoh). Both take the same calls, so a host
//! switches with the one line that opens the handle.
//!
//! Rules of the boundary: caller-owned buffers (lengths given by the wheel count of the
//! start), `int` status codes (`RAILTRACK_OK = 0`, negative on error) with the text of the last
//! error in a thread-local buffer ([`railtrack_last_error`]), and no panic ever crosses it
//! (every entry point runs under the one guard of [`crate::ffi::Poison`]: a handle whose call
//! panicked fails every later call with that message). A handle may be used by one thread at a
//! time; different handles are independent.

#![allow(clippy::missing_safety_doc)] // the safety contract of every function is in the header

use std::cell::RefCell;
use std::ffi::{c_char, c_int, CStr};

use super::{catch, HandleError, HandleErrorKind, Poison, TrackHandle, MAX_WHEELS};
use crate::cosim::transport::{TransportConfig, TransportKind, WaitMode};
use crate::scenario::Scenario;
use crate::track::{Coupling, StepOutput};

/// Version of the C ABI (`RAILTRACK_ABI_VERSION` of the header). 2: the step outputs carry
/// every answer (penetration, rail velocity and acceleration, rail irregularities, probes),
/// `railtrack_start` prepares step 0, `railtrack_integrator`, `railtrack_release`. 3:
/// `railtrack_integrator_info` carries generalized-α's `alpha_m`, `alpha_f`. 4: the step outputs
/// end with `rail_irregularity_end_m` (the rail's irregularity at `x_end_m`). 5: the 3-D track:
/// `railtrack_set_lateral` and `railtrack_get_lateral` (the other calls and records unchanged).
/// 6: bridges and slab track: `railtrack_get_structure`. 7: `railtrack_realtime`, the calling
/// thread's real-time mode.
pub const ABI_VERSION: u32 = 7;

/// `railtrack_realtime`: the memory was locked.
pub const RAILTRACK_REALTIME_LOCKED: u32 = 1;
/// `railtrack_realtime`: the thread was pinned to its core.
pub const RAILTRACK_REALTIME_PINNED: u32 = 2;
/// `railtrack_realtime`: the thread runs under `SCHED_FIFO`.
pub const RAILTRACK_REALTIME_FIFO: u32 = 4;

/// Success.
pub const RAILTRACK_OK: c_int = 0;
/// A bad argument (null pointer, out-of-range count or value).
pub const RAILTRACK_ERR_ARGUMENT: c_int = -1;
/// The scenario is invalid (the key, value and range are in the last error).
pub const RAILTRACK_ERR_SCENARIO: c_int = -2;
/// The track (embedded) or the server refused the call; the last error holds its status and
/// message; the state is unchanged.
pub const RAILTRACK_ERR_REFUSED: c_int = -3;
/// The transport failed (client handles).
pub const RAILTRACK_ERR_TRANSPORT: c_int = -4;
/// An internal error was caught at the boundary; the handle is poisoned (only
/// `railtrack_close` is left).
pub const RAILTRACK_ERR_INTERNAL: c_int = -5;
/// A caller buffer is too small (the needed size is returned where the call says).
pub const RAILTRACK_ERR_BUFFER: c_int = -6;
/// Not available on this kind of handle.
pub const RAILTRACK_ERR_UNSUPPORTED: c_int = -7;

/// Columns of one probe row of [`StepOutputs::probes`]: `x_m, rail_disp_m, rail_vel_m_s,
/// rail_acc_m_s2, sleeper_disp_m, sleeper_vel_m_s, sleeper_acc_m_s2, rail`.
pub const PROBE_COLUMNS: usize = crate::track::ProbeAnswer::COLUMNS;

/// Columns of one row of [`LateralOutputs::probes`]: `lat_disp_m, lat_vel_m_s, lat_acc_m_s2,
/// roll_rad, roll_rate_rad_s, roll_acc_rad_s2`.
pub const LATERAL_PROBE_COLUMNS: usize = crate::track::lateral_part::LateralValues::COLUMNS;

/// Columns of one row of `railtrack_get_structure`: `kind` (0 the ground, 1 a bridge deck,
/// 2 a slab), `disp_m, vel_m_s, acc_m_s2` of the structure under the probe.
pub const STRUCTURE_PROBE_COLUMNS: usize = crate::track::StructureValues::COLUMNS;

thread_local! {
    static LAST_ERROR: RefCell<String> = const { RefCell::new(String::new()) };
}

fn set_error(text: impl Into<String>) {
    LAST_ERROR.with(|e| *e.borrow_mut() = text.into());
}

type Failure = (c_int, String);

fn code_of(e: HandleError) -> Failure {
    let code = match e.kind {
        HandleErrorKind::Argument => RAILTRACK_ERR_ARGUMENT,
        HandleErrorKind::Scenario => RAILTRACK_ERR_SCENARIO,
        HandleErrorKind::Refused => RAILTRACK_ERR_REFUSED,
        HandleErrorKind::Transport => RAILTRACK_ERR_TRANSPORT,
        HandleErrorKind::Unsupported => RAILTRACK_ERR_UNSUPPORTED,
    };
    (code, e.message)
}

fn report(r: Result<Result<(), Failure>, String>) -> c_int {
    match r {
        Ok(Ok(())) => RAILTRACK_OK,
        Ok(Err((code, text))) => {
            set_error(text);
            code
        }
        Err(text) => {
            set_error(text);
            RAILTRACK_ERR_INTERNAL
        }
    }
}

/// A call without a handle, panics caught.
fn guard(f: impl FnOnce() -> Result<(), Failure>) -> c_int {
    report(catch(f))
}

/// A call on handle `h`, under its poison guard.
unsafe fn with(h: *mut Handle, f: impl FnOnce(&mut TrackHandle) -> Result<(), Failure>) -> c_int {
    if h.is_null() {
        set_error("handle: null pointer");
        return RAILTRACK_ERR_ARGUMENT;
    }
    // SAFETY: a non-null handle comes from `railtrack_open_*` and is not yet closed.
    let h = unsafe { &mut *h };
    let inner = &mut h.inner;
    report(h.poison.guard(|| f(inner)))
}

fn arg(text: impl Into<String>) -> Failure {
    (RAILTRACK_ERR_ARGUMENT, text.into())
}

/// The opaque handle of the header (`railtrack_t`).
pub struct Handle {
    inner: TrackHandle,
    poison: Poison,
}

unsafe fn slice<'a>(p: *const f64, n: usize, what: &str) -> Result<&'a [f64], Failure> {
    if p.is_null() {
        return Err(arg(format!("{what}: null pointer")));
    }
    // SAFETY: the caller passes `n` readable doubles (the header's contract).
    Ok(unsafe { std::slice::from_raw_parts(p, n) })
}

unsafe fn opt_slice<'a>(p: *const f64, n: usize) -> Option<&'a [f64]> {
    // SAFETY: a non-null input points to `n` readable doubles (the header's contract).
    (!p.is_null()).then(|| unsafe { std::slice::from_raw_parts(p, n) })
}

unsafe fn out<'a>(p: *mut f64, n: usize) -> Option<&'a mut [f64]> {
    // SAFETY: a non-null output points to `n` writable doubles (the header's contract).
    (!p.is_null()).then(|| unsafe { std::slice::from_raw_parts_mut(p, n) })
}

unsafe fn text<'a>(p: *const c_char, what: &str) -> Result<&'a str, Failure> {
    if p.is_null() {
        return Err(arg(format!("{what}: null pointer")));
    }
    // SAFETY: a NUL-terminated string (the header's contract).
    unsafe { CStr::from_ptr(p) }.to_str().map_err(|e| {
        arg(format!(
            "{what}: not UTF-8 (valid up to byte {})",
            e.valid_up_to()
        ))
    })
}

/// The ABI version ([`ABI_VERSION`]).
#[no_mangle]
pub extern "C" fn railtrack_abi_version() -> u32 {
    ABI_VERSION
}

/// The crate version as a static NUL-terminated string.
#[no_mangle]
pub extern "C" fn railtrack_version() -> *const c_char {
    concat!(env!("CARGO_PKG_VERSION"), "\0").as_ptr().cast()
}

/// Puts the calling thread (a client's stepping thread) into the real-time mode of `railtrack
/// vehicle --realtime` ([`crate::cosim::realtime`]): memory locked, stack prefaulted, pinned to
/// `cpu` (−1: the first core this process may use) and under `SCHED_FIFO` at `priority`
/// (1–99). `*granted` (may be NULL) receives the `RAILTRACK_REALTIME_*` bits of what holds;
/// what the host refused is in `railtrack_last_error` (empty when all holds). A core outside
/// the process's set or a priority outside 1–99: `RAILTRACK_ERR_ARGUMENT`, nothing done.
#[no_mangle]
pub unsafe extern "C" fn railtrack_realtime(cpu: i32, priority: i32, granted: *mut u32) -> c_int {
    use crate::cosim::realtime::{check, enter, RealtimeOptions};
    let opts = RealtimeOptions {
        cpu: usize::try_from(cpu).ok(),
        server: false,
        priority,
    };
    if cpu < -1 {
        set_error(format!(
            "cpu = {cpu}: must be -1 (the first core) or a core index"
        ));
        return RAILTRACK_ERR_ARGUMENT;
    }
    if let Err(e) = check(&opts, crate::cosim::realtime::Naming::Arguments) {
        set_error(e);
        return RAILTRACK_ERR_ARGUMENT;
    }
    let r = enter(&opts);
    let bits = u32::from(r.locked.is_ok()) * RAILTRACK_REALTIME_LOCKED
        + u32::from(r.pinned.is_ok()) * RAILTRACK_REALTIME_PINNED
        + u32::from(r.fifo.is_ok()) * RAILTRACK_REALTIME_FIFO;
    set_error(r.warnings().join("; "));
    if !granted.is_null() {
        // SAFETY: a non-null `granted` points to a writable u32 (the header's contract).
        unsafe { *granted = bits };
    }
    RAILTRACK_OK
}

/// Copies the last error of this thread into `buf` (NUL-terminated, truncated to `len`) and
/// returns its full length in bytes (without the NUL).
#[no_mangle]
pub unsafe extern "C" fn railtrack_last_error(buf: *mut c_char, len: usize) -> usize {
    LAST_ERROR.with(|e| {
        let e = e.borrow();
        if !buf.is_null() && len > 0 {
            let mut n = e.len().min(len - 1);
            while !e.is_char_boundary(n) {
                n -= 1;
            }
            // SAFETY: `buf` has `len` writable bytes (the header's contract).
            unsafe {
                std::ptr::copy_nonoverlapping(e.as_ptr(), buf.cast::<u8>(), n);
                *buf.add(n) = 0;
            }
        }
        e.len()
    })
}

fn put(out_handle: *mut *mut Handle, inner: TrackHandle) {
    let h = Box::into_raw(Box::new(Handle {
        inner,
        poison: Poison::default(),
    }));
    // SAFETY: checked non-null by the caller.
    unsafe { *out_handle = h };
}

/// Opens an embedded track: the scenario TOML text `scenario_toml` layered over the embedded
/// default (NULL: the default itself).
#[no_mangle]
pub unsafe extern "C" fn railtrack_open_embedded(
    scenario_toml: *const c_char,
    out_handle: *mut *mut Handle,
) -> c_int {
    guard(|| {
        if out_handle.is_null() {
            return Err(arg("out_handle: null pointer"));
        }
        let t = if scenario_toml.is_null() {
            None
        } else {
            Some(unsafe { text(scenario_toml, "scenario_toml")? })
        };
        let sc = Scenario::from_toml_layers(t, "scenario_toml", &[])
            .map_err(|e| (RAILTRACK_ERR_SCENARIO, e.to_string()))?;
        put(out_handle, TrackHandle::embedded(&sc).map_err(code_of)?);
        Ok(())
    })
}

/// Opens a client of `railtrack serve --instance <instance>` (the adaptive hybrid wait,
/// `spin`; `timeout_s` for the server and every answer). Δt, θ and the track length are known after the start.
#[no_mangle]
pub unsafe extern "C" fn railtrack_open_client(
    instance: *const c_char,
    timeout_s: f64,
    out_handle: *mut *mut Handle,
) -> c_int {
    guard(|| {
        if out_handle.is_null() {
            return Err(arg("out_handle: null pointer"));
        }
        let name = unsafe { text(instance, "instance")? };
        let h = TrackHandle::client(
            name,
            &TransportConfig::iceoryx2(),
            WaitMode::Spin,
            timeout_s,
        )
        .map_err(code_of)?;
        put(out_handle, h);
        Ok(())
    })
}

/// Opens a client handle of the server instance `instance` over `transport`: `"iceoryx2"`
/// (as [`railtrack_open_client`]) or `"zenoh"` (a server on another host; needs a library
/// built with the `zenoh` feature), with the zenoh configuration file `zenoh_config` (JSON5;
/// NULL for zenoh's defaults; must be NULL with iceoryx2). Waits up to `timeout_s` for the
/// server and for every answer.
#[no_mangle]
pub unsafe extern "C" fn railtrack_open_client_transport(
    instance: *const c_char,
    transport: *const c_char,
    zenoh_config: *const c_char,
    timeout_s: f64,
    out_handle: *mut *mut Handle,
) -> c_int {
    unsafe {
        railtrack_open_client_wait(instance, transport, zenoh_config, 0, timeout_s, out_handle)
    }
}

/// As [`railtrack_open_client_transport`], waiting for answers the way `wait` says: 0 busy
/// polling (lowest latency, one core busy), 1 spin then block (the server's default), 2 block.
#[no_mangle]
pub unsafe extern "C" fn railtrack_open_client_wait(
    instance: *const c_char,
    transport: *const c_char,
    zenoh_config: *const c_char,
    wait: u32,
    timeout_s: f64,
    out_handle: *mut *mut Handle,
) -> c_int {
    guard(|| {
        if out_handle.is_null() {
            return Err(arg("out_handle: null pointer"));
        }
        let name = unsafe { text(instance, "instance")? };
        let kind_name = unsafe { text(transport, "transport")? };
        let kind = TransportKind::from_name(kind_name).ok_or_else(|| {
            arg(format!(
                "transport = {kind_name:?}: expected \"iceoryx2\" or \"zenoh\""
            ))
        })?;
        let wait = match wait {
            0 => WaitMode::Busy,
            1 => WaitMode::Spin,
            2 => WaitMode::Block,
            w => {
                return Err(arg(format!(
                    "wait = {w}: expected 0 (busy), 1 (spin) or 2 (block)"
                )))
            }
        };
        let config = TransportConfig {
            kind,
            zenoh_config: if zenoh_config.is_null() {
                None
            } else {
                Some(unsafe { text(zenoh_config, "zenoh_config")? }.into())
            },
        };
        put(
            out_handle,
            TrackHandle::client(name, &config, wait, timeout_s).map_err(code_of)?,
        );
        Ok(())
    })
}

/// Closes a handle (NULL is ignored). A client handle ends its session (the server keeps
/// serving for another client); it does not stop the server.
#[no_mangle]
pub unsafe extern "C" fn railtrack_close(h: *mut Handle) {
    if !h.is_null() {
        let _ = catch(|| {
            // SAFETY: from `railtrack_open_*`, closed once.
            drop(unsafe { Box::from_raw(h) });
        });
    }
}

/// Δt (s), the collocation fraction θ and the modelled track length (m); NaN for a client
/// before its start.
#[no_mangle]
pub unsafe extern "C" fn railtrack_info(
    h: *mut Handle,
    dt_s: *mut f64,
    theta: *mut f64,
    track_length_m: *mut f64,
) -> c_int {
    unsafe {
        with(h, |h| {
            let (dt, th, len) = h.info();
            for (p, v) in [(dt_s, dt), (theta, th), (track_length_m, len)] {
                if let Some(o) = out(p, 1) {
                    o[0] = v;
                }
            }
            Ok(())
        })
    }
}

/// The track's integrator (`railtrack_integrator_info` of the header).
#[repr(C)]
#[derive(Debug, Clone, Copy, Default)]
pub struct IntegratorInfo {
    /// 1 Wilson-θ, 2 Newmark average acceleration, 3 HHT-α, 4 generalized-α (Chung–Hulbert),
    /// 5 generalized-α (Arnold–Brüls: the same displacements and forces, accelerations at the
    /// step's end).
    pub kind: u32,
    /// Zero.
    pub reserved: u32,
    /// Collocation fraction θ (Wilson-θ's θ; 1 otherwise).
    pub theta: f64,
    /// Newmark β of the step.
    pub beta: f64,
    /// Newmark γ.
    pub gamma: f64,
    /// HHT α (0 for the other schemes).
    pub alpha: f64,
    /// Generalized-α `α_m`, Chung–Hulbert form (0 for the other schemes).
    pub alpha_m: f64,
    /// Generalized-α `α_f` (HHT-α: −α; 0 for Wilson-θ and Newmark).
    pub alpha_f: f64,
}

/// The track's integrator scheme and coefficients (client handles: the server's, from the
/// answer to their last handshake; before it `RAILTRACK_ERR_REFUSED`).
#[no_mangle]
pub unsafe extern "C" fn railtrack_integrator(h: *mut Handle, info: *mut IntegratorInfo) -> c_int {
    unsafe {
        with(h, |h| {
            if info.is_null() {
                return Err(arg("info: null pointer"));
            }
            let i = h.integrator().map_err(code_of)?;
            // SAFETY: checked non-null.
            *info = IntegratorInfo {
                kind: i.code(),
                reserved: 0,
                theta: i.theta,
                beta: i.beta,
                gamma: i.gamma,
                alpha: i.alpha,
                alpha_m: i.alpha_m,
                alpha_f: i.alpha_f,
            };
            Ok(())
        })
    }
}

/// Sets the rail of the first `n` wheels for the next start (`rails[j]` 0 left or 1 right;
/// the others stay on rail 0). On a one-rail track every wheel is on rail 0.
#[no_mangle]
pub unsafe extern "C" fn railtrack_set_rails(h: *mut Handle, n: u32, rails: *const u8) -> c_int {
    unsafe {
        with(h, |h| {
            let n = n as usize;
            if n > MAX_WHEELS {
                return Err(arg(format!("n = {n}: must be in 0..={MAX_WHEELS}")));
            }
            if n > 0 && rails.is_null() {
                return Err(arg("rails: null pointer"));
            }
            let r = if n == 0 {
                &[][..]
            } else {
                // SAFETY: `n` readable bytes (the header's contract).
                std::slice::from_raw_parts(rails, n)
            };
            h.set_rails(r).map_err(code_of)
        })
    }
}

/// The outputs of a start or a step (every pointer may be NULL; lengths `n` or `n × n`
/// row-major).
#[repr(C)]
pub struct StepOutputs {
    /// Contact force at the collocation time, N.
    pub contact_force_n: *mut f64,
    /// Rail displacement under each wheel at `t + Δt` (at `x_end_m`), m.
    pub rail_disp_m: *mut f64,
    /// Rail displacement at the collocation time without contact forces, m.
    pub w_free_m: *mut f64,
    /// Rail compliance of this step, m/N (`n × n`).
    pub compliance: *mut f64,
    /// With `RAILTRACK_PREPARE_NEXT`: `w_free` of the next step, m.
    pub next_w_free_m: *mut f64,
    /// With `RAILTRACK_PREPARE_NEXT`: compliance of the next step, m/N (`n × n`).
    pub next_compliance: *mut f64,
    /// Penetration at the collocation time, m (force coupling: the contact law's for the
    /// force).
    pub penetration_m: *mut f64,
    /// Rail displacement under each wheel at the collocation time, `w_free + H Q`, m.
    pub rail_disp_colloc_m: *mut f64,
    /// Rail velocity under each wheel at `t + Δt`, m/s.
    pub rail_vel_m_s: *mut f64,
    /// Rail acceleration under each wheel at `t + Δt`, m/s².
    pub rail_acc_m_s2: *mut f64,
    /// The rail's irregularity under each wheel (on its rail) at its collocation position, m.
    pub rail_irregularity_m: *mut f64,
    /// With `RAILTRACK_PREPARE_NEXT`: the same at `next_x_m`, m.
    pub next_rail_irregularity_m: *mut f64,
    /// Probe rows, [`PROBE_COLUMNS`] doubles each (`x_m, rail_disp_m, rail_vel_m_s,
    /// rail_acc_m_s2, sleeper_disp_m, sleeper_vel_m_s, sleeper_acc_m_s2, rail`), room for
    /// `probe_capacity` rows.
    pub probes: *mut f64,
    /// Rows `probes` has room for.
    pub probe_capacity: u32,
    /// Receives the number of probe rows of the answer (may be NULL); with a larger number
    /// than `probe_capacity` only `probe_capacity` rows are written.
    pub n_probes: *mut u32,
    /// ABI 4: the rail's irregularity under each wheel at its end-of-step position `x_end_m`
    /// (Wilson-θ: where the contact force at `t + Δt` is the law's), m.
    pub rail_irregularity_end_m: *mut f64,
}

/// `f` of every wheel of `o` into the caller's `p` (room for one value per wheel; NULL: not
/// written).
unsafe fn per_wheel(o: &StepOutput, p: *mut f64, f: fn(&crate::track::WheelAnswer) -> f64) {
    if let Some(v) = unsafe { out(p, o.wheels.len()) } {
        for (x, w) in v.iter_mut().zip(&o.wheels) {
            *x = f(w);
        }
    }
}

/// Writes the typed answer `o` into the caller's buffers.
unsafe fn write_outputs(o: &StepOutput, outputs: *const StepOutputs) {
    if outputs.is_null() {
        return;
    }
    // SAFETY: a non-null pointer to a `StepOutputs` (the header's contract).
    let d = unsafe { &*outputs };
    let n = o.wheels.len();
    let per = |p: *mut f64, f: fn(&crate::track::WheelAnswer) -> f64| unsafe { per_wheel(o, p, f) };
    per(d.contact_force_n, |w| w.contact_force_n);
    per(d.rail_disp_m, |w| w.rail_disp_m);
    per(d.w_free_m, |w| w.w_free_m);
    per(d.next_w_free_m, |w| w.next_w_free_m);
    per(d.penetration_m, |w| w.penetration_m);
    per(d.rail_disp_colloc_m, |w| w.rail_disp_colloc_m);
    per(d.rail_vel_m_s, |w| w.rail_vel_m_s);
    per(d.rail_acc_m_s2, |w| w.rail_acc_m_s2);
    per(d.rail_irregularity_m, |w| w.rail_irregularity_m);
    per(d.next_rail_irregularity_m, |w| w.next_rail_irregularity_m);
    per(d.rail_irregularity_end_m, |w| w.rail_irregularity_end_m);
    if let Some(v) = unsafe { out(d.compliance, n * n) } {
        v.copy_from_slice(&o.compliance);
    }
    if let Some(v) = unsafe { out(d.next_compliance, n * n) } {
        v.copy_from_slice(&o.next_compliance);
    }
    if !d.n_probes.is_null() {
        // SAFETY: checked non-null.
        unsafe { *d.n_probes = o.probes.len() as u32 };
    }
    let rows = o.probes.len().min(d.probe_capacity as usize);
    if let Some(v) = unsafe { out(d.probes, rows * PROBE_COLUMNS) } {
        for (row, p) in v.chunks_exact_mut(PROBE_COLUMNS).zip(&o.probes) {
            row.copy_from_slice(&p.row());
        }
    }
}

/// The lateral answers of the last start or step on the 3-D track (every pointer may be NULL;
/// lengths `n` or `n × n` row-major). Lateral displacements are those of the running surface
/// `v + h φ`, positive towards rail 1; roll positive when it moves the head towards rail 1.
#[repr(C)]
pub struct LateralOutputs {
    /// Lateral displacement under each wheel at `t + Δt` (at `x_end_m`), m.
    pub rail_lat_disp_m: *mut f64,
    /// Its velocity, m/s.
    pub rail_lat_vel_m_s: *mut f64,
    /// Roll of the rail under each wheel at `t + Δt`, rad.
    pub rail_roll_rad: *mut f64,
    /// Its rate, rad/s.
    pub rail_roll_rate_rad_s: *mut f64,
    /// Lateral displacement under each wheel at the collocation time, m.
    pub rail_lat_disp_colloc_m: *mut f64,
    /// Roll under each wheel at the collocation time, rad.
    pub rail_roll_colloc_rad: *mut f64,
    /// Lateral displacement at the collocation time without any wheel force, m.
    pub lat_free_m: *mut f64,
    /// Its velocity without any wheel force, m/s (with forces:
    /// `+ γ/(β θ Δt) (rail_lat_disp_colloc_m − lat_free_m)`).
    pub lat_vel_free_m_s: *mut f64,
    /// `H_QY`: vertical displacement of contact point `i` per lateral force of wheel `j`, m/N.
    pub compliance_qy: *mut f64,
    /// `H_YY`: lateral displacement of surface `i` per lateral force of wheel `j`, m/N.
    pub compliance_yy: *mut f64,
    /// With `RAILTRACK_PREPARE_NEXT`: `lat_free_m` of the next step, m.
    pub next_lat_free_m: *mut f64,
    /// With `RAILTRACK_PREPARE_NEXT`: `lat_vel_free_m_s` of the next step, m/s.
    pub next_lat_vel_free_m_s: *mut f64,
    /// With `RAILTRACK_PREPARE_NEXT`: `H_QY` of the next step, m/N.
    pub next_compliance_qy: *mut f64,
    /// With `RAILTRACK_PREPARE_NEXT`: `H_YY` of the next step, m/N.
    pub next_compliance_yy: *mut f64,
    /// Probe rows, [`LATERAL_PROBE_COLUMNS`] doubles each, in the order of the step outputs'
    /// probes, room for `probe_capacity` rows.
    pub probes: *mut f64,
    /// Rows `probes` has room for.
    pub probe_capacity: u32,
    /// Receives the number of probe rows (may be NULL).
    pub n_probes: *mut u32,
}

/// Sets the lateral forces `lateral_force_n[n]` (N, on the running surface, towards rail 1)
/// and contact offsets `contact_offset_m[n]` (m, from the rail's centre line, towards rail 1,
/// |e| ≤ 0.05) of the first `n` wheels for the next start and every following step (the other
/// wheels: 0; `n = 0` clears them). Needs a 3-D track (`track.model = "3d"`): the start or step
/// refuses non-zero values on a vertical one. A client handle opens a lateral session at its
/// next start when they are set; on a running session that is not lateral they are refused.
#[no_mangle]
pub unsafe extern "C" fn railtrack_set_lateral(
    h: *mut Handle,
    n: u32,
    lateral_force_n: *const f64,
    contact_offset_m: *const f64,
) -> c_int {
    unsafe {
        with(h, |h| {
            let n = n as usize;
            if n > MAX_WHEELS {
                return Err(arg(format!("n = {n}: must be in 0..={MAX_WHEELS}")));
            }
            let (y, e) = if n == 0 {
                (&[][..], &[][..])
            } else {
                (
                    slice(lateral_force_n, n, "lateral_force_n")?,
                    slice(contact_offset_m, n, "contact_offset_m")?,
                )
            };
            h.set_lateral(y, e).map_err(code_of)
        })
    }
}

/// Copies the structure under every probe of the last start or step (a track with a bridge
/// deck or a slab) into `rows` (`capacity` rows of [`STRUCTURE_PROBE_COLUMNS`], may be NULL);
/// `n_rows` (may be NULL) receives the number of probes. A track with neither:
/// `RAILTRACK_ERR_UNSUPPORTED`.
#[no_mangle]
pub unsafe extern "C" fn railtrack_get_structure(
    h: *mut Handle,
    rows: *mut f64,
    capacity: u32,
    n_rows: *mut u32,
) -> c_int {
    unsafe {
        with(h, |h| {
            let o = h.output();
            if o.structure_probes.is_empty() {
                return Err((
                    RAILTRACK_ERR_UNSUPPORTED,
                    "no structure under the probes: they come from a start or step on a track \
                     with a bridge deck ([[track.bridge]]) or a slab (track.structure = \"slab\") \
                     and at least one probe (cosim.probes_x_m)"
                        .into(),
                ));
            }
            if !n_rows.is_null() {
                // SAFETY: checked non-null.
                *n_rows = o.structure_probes.len() as u32;
            }
            let k = o.structure_probes.len().min(capacity as usize);
            if let Some(v) = out(rows, k * STRUCTURE_PROBE_COLUMNS) {
                for (row, p) in v
                    .chunks_exact_mut(STRUCTURE_PROBE_COLUMNS)
                    .zip(&o.structure_probes)
                {
                    row.copy_from_slice(&p.row());
                }
            }
            Ok(())
        })
    }
}

/// Copies the lateral answers of the last start or step into `outputs` (3-D track; on a
/// vertical track `RAILTRACK_ERR_UNSUPPORTED`).
#[no_mangle]
pub unsafe extern "C" fn railtrack_get_lateral(
    h: *mut Handle,
    outputs: *const LateralOutputs,
) -> c_int {
    unsafe {
        with(h, |h| {
            let o = h.output();
            if o.compliance_yy.len() != o.wheels.len() * o.wheels.len() || o.wheels.is_empty() {
                return Err((
                    RAILTRACK_ERR_UNSUPPORTED,
                    "no lateral answers: they come from a start or step on a 3-D track \
                     (track.model = \"3d\"; client handles: railtrack_set_lateral before the \
                     start)"
                        .into(),
                ));
            }
            write_lateral(o, outputs);
            Ok(())
        })
    }
}

/// Writes the lateral answers of `o` into the caller's buffers.
unsafe fn write_lateral(o: &StepOutput, outputs: *const LateralOutputs) {
    if outputs.is_null() {
        return;
    }
    // SAFETY: a non-null pointer to a `LateralOutputs` (the header's contract).
    let d = unsafe { &*outputs };
    let n = o.wheels.len();
    let per = |p: *mut f64, f: fn(&crate::track::WheelAnswer) -> f64| unsafe { per_wheel(o, p, f) };
    per(d.rail_lat_disp_m, |w| w.rail_lat_disp_m);
    per(d.rail_lat_vel_m_s, |w| w.rail_lat_vel_m_s);
    per(d.rail_roll_rad, |w| w.rail_roll_rad);
    per(d.rail_roll_rate_rad_s, |w| w.rail_roll_rate_rad_s);
    per(d.rail_lat_disp_colloc_m, |w| w.rail_lat_disp_colloc_m);
    per(d.rail_roll_colloc_rad, |w| w.rail_roll_colloc_rad);
    per(d.lat_free_m, |w| w.lat_free_m);
    per(d.lat_vel_free_m_s, |w| w.lat_vel_free_m_s);
    per(d.next_lat_free_m, |w| w.next_lat_free_m);
    per(d.next_lat_vel_free_m_s, |w| w.next_lat_vel_free_m_s);
    for (p, m) in [
        (d.compliance_qy, &o.compliance_qy),
        (d.compliance_yy, &o.compliance_yy),
        (d.next_compliance_qy, &o.next_compliance_qy),
        (d.next_compliance_yy, &o.next_compliance_yy),
    ] {
        if m.len() == n * n {
            if let Some(v) = unsafe { out(p, n * n) } {
                v.copy_from_slice(m);
            }
        }
    }
    if !d.n_probes.is_null() {
        // SAFETY: checked non-null.
        unsafe { *d.n_probes = o.lateral_probes.len() as u32 };
    }
    let rows = o.lateral_probes.len().min(d.probe_capacity as usize);
    if let Some(v) = unsafe { out(d.probes, rows * LATERAL_PROBE_COLUMNS) } {
        for (row, p) in v
            .chunks_exact_mut(LATERAL_PROBE_COLUMNS)
            .zip(&o.lateral_probes)
        {
            row.copy_from_slice(&[
                p.lat_disp_m,
                p.lat_vel_m_s,
                p.lat_acc_m_s2,
                p.roll_rad,
                p.roll_rate_rad_s,
                p.roll_acc_rad_s2,
            ]);
        }
    }
}

fn coupling_of(code: u32) -> Result<Coupling, Failure> {
    match code {
        1 => Ok(Coupling::Displacement),
        2 => Ok(Coupling::Force),
        c => Err(arg(format!(
            "coupling = {c}: expected 1 (displacement) or 2 (force)"
        ))),
    }
}

/// Starts a session: `n_wheels` wheels at `x_m` (m) carrying `static_load_n` (N) in static
/// equilibrium, `coupling` 1 (the track solves the contact from wheel displacements) or 2
/// (the caller sends contact forces), Δt `dt_s` (must be the track's); `next_x_m` (may be
/// NULL) prepares step 0 at those collocation positions. Writes every answer into `outputs`
/// (may be NULL): the static loads as contact forces, the rail under each wheel, the rail
/// irregularities, the probes, and with `next_x_m` the `next_*` of step 0.
#[no_mangle]
pub unsafe extern "C" fn railtrack_start(
    h: *mut Handle,
    n_wheels: u32,
    coupling_mode: u32,
    dt_s: f64,
    x_m: *const f64,
    static_load_n: *const f64,
    wheel_radius_m: f64,
    next_x_m: *const f64,
    outputs: *const StepOutputs,
) -> c_int {
    unsafe {
        with(h, |h| {
            let n = n_wheels as usize;
            if !(1..=MAX_WHEELS).contains(&n) {
                return Err(arg(format!("n_wheels = {n}: must be in 1..={MAX_WHEELS}")));
            }
            let c = coupling_of(coupling_mode)?;
            let x = slice(x_m, n, "x_m")?;
            let p = slice(static_load_n, n, "static_load_n")?;
            let nx = opt_slice(next_x_m, n);
            let o = h
                .start(c, dt_s, x, p, wheel_radius_m, nx)
                .map_err(code_of)?;
            write_outputs(o, outputs);
            Ok(())
        })
    }
}

/// Starts a session (as [`railtrack_start`] without preparing step 0); writes the rail
/// displacement under each wheel (`rail_disp_m`, may be NULL).
#[no_mangle]
pub unsafe extern "C" fn railtrack_handshake(
    h: *mut Handle,
    n_wheels: u32,
    coupling_mode: u32,
    dt_s: f64,
    x_m: *const f64,
    static_load_n: *const f64,
    wheel_radius_m: f64,
    rail_disp_m: *mut f64,
) -> c_int {
    let o = StepOutputs {
        contact_force_n: std::ptr::null_mut(),
        rail_disp_m,
        w_free_m: std::ptr::null_mut(),
        compliance: std::ptr::null_mut(),
        next_w_free_m: std::ptr::null_mut(),
        next_compliance: std::ptr::null_mut(),
        penetration_m: std::ptr::null_mut(),
        rail_disp_colloc_m: std::ptr::null_mut(),
        rail_vel_m_s: std::ptr::null_mut(),
        rail_acc_m_s2: std::ptr::null_mut(),
        rail_irregularity_m: std::ptr::null_mut(),
        next_rail_irregularity_m: std::ptr::null_mut(),
        probes: std::ptr::null_mut(),
        probe_capacity: 0,
        n_probes: std::ptr::null_mut(),
        rail_irregularity_end_m: std::ptr::null_mut(),
    };
    unsafe {
        railtrack_start(
            h,
            n_wheels,
            coupling_mode,
            dt_s,
            x_m,
            static_load_n,
            wheel_radius_m,
            std::ptr::null(),
            &o,
        )
    }
}

/// One time step from `t = k Δt`: wheels at the collocation positions `x_m` and at `x_end_m` at
/// `t + Δt`; `input` is the wheel displacement (coupling 1, m) or the contact force (coupling
/// 2, N) at the collocation time; `irregularity_m` (coupling 1, may be NULL: 0); `next_x_m`
/// with `flags & RAILTRACK_PREPARE_NEXT` (the next step's collocation positions).
/// `flags & RAILTRACK_TENTATIVE`: compute without committing.
#[no_mangle]
pub unsafe extern "C" fn railtrack_step(
    h: *mut Handle,
    step_flags: u32,
    x_m: *const f64,
    x_end_m: *const f64,
    input: *const f64,
    irregularity_m: *const f64,
    next_x_m: *const f64,
    outputs: *const StepOutputs,
) -> c_int {
    unsafe {
        with(h, |th| {
            let n = th.n_wheels();
            if n == 0 {
                return Err((
                    RAILTRACK_ERR_REFUSED,
                    "no session: call railtrack_start or railtrack_handshake first".into(),
                ));
            }
            if step_flags & !3 != 0 {
                return Err(arg(format!("flags = {step_flags:#x}: unknown bits")));
            }
            let x = slice(x_m, n, "x_m")?;
            let xe = slice(x_end_m, n, "x_end_m")?;
            let inp = slice(input, n, "input")?;
            let irr = opt_slice(irregularity_m, n);
            let nx = if step_flags & 2 != 0 {
                Some(slice(next_x_m, n, "next_x_m")?)
            } else {
                None
            };
            let o = th
                .step_arrays(x, xe, inp, irr, nx, step_flags & 1 != 0)
                .map_err(code_of)?;
            write_outputs(o, outputs);
            Ok(())
        })
    }
}

/// Writes the embedded session's complete state into `buf` (capacity `cap` bytes) and its
/// size into `len`; with a too small (or NULL) buffer, `RAILTRACK_ERR_BUFFER` and the needed
/// size in `len`. Client handles: `RAILTRACK_ERR_UNSUPPORTED` (the server checkpoints to files).
#[no_mangle]
pub unsafe extern "C" fn railtrack_checkpoint(
    h: *mut Handle,
    buf: *mut u8,
    cap: usize,
    len: *mut usize,
) -> c_int {
    unsafe {
        with(h, |h| {
            if len.is_null() {
                return Err(arg("len: null pointer"));
            }
            let bytes = h.checkpoint().map_err(code_of)?;
            // SAFETY: checked non-null.
            *len = bytes.len();
            if buf.is_null() || cap < bytes.len() {
                return Err((
                    RAILTRACK_ERR_BUFFER,
                    format!("buffer of {cap} bytes; {} needed", bytes.len()),
                ));
            }
            // SAFETY: `buf` has `cap ≥ bytes.len()` writable bytes.
            std::ptr::copy_nonoverlapping(bytes.as_ptr(), buf, bytes.len());
            Ok(())
        })
    }
}

/// Restores a state written by [`railtrack_checkpoint`] (embedded handles); nothing changes
/// when it is refused.
#[no_mangle]
pub unsafe extern "C" fn railtrack_restore(h: *mut Handle, buf: *const u8, len: usize) -> c_int {
    unsafe {
        with(h, |h| {
            if buf.is_null() {
                return Err(arg("buf: null pointer"));
            }
            // SAFETY: `buf` has `len` readable bytes.
            let bytes = std::slice::from_raw_parts(buf, len);
            h.restore(bytes).map_err(code_of)
        })
    }
}

/// Back to the state of the start.
#[no_mangle]
pub unsafe extern "C" fn railtrack_reset(h: *mut Handle) -> c_int {
    unsafe { with(h, |h| h.reset().map_err(code_of)) }
}

/// A round trip without effect (checks the server is there).
#[no_mangle]
pub unsafe extern "C" fn railtrack_ping(h: *mut Handle) -> c_int {
    unsafe { with(h, |h| h.ping().map_err(code_of)) }
}

/// Ends the session (a client's server keeps serving and accepts another client; an
/// embedded track waits for the next start).
#[no_mangle]
pub unsafe extern "C" fn railtrack_release(h: *mut Handle) -> c_int {
    unsafe { with(h, |h| h.release().map_err(code_of)) }
}

/// Asks the server to stop (client handles; embedded handles: no effect).
#[no_mangle]
pub unsafe extern "C" fn railtrack_shutdown(h: *mut Handle) -> c_int {
    unsafe { with(h, |h| h.shutdown().map_err(code_of)) }
}

//! The C ABI (`interfaces/railtrack.h`): one opaque handle over either the track solved in the
//! caller's process (**embedded**, a [`Session`] behind the same request/response semantics as
//! the server) or a running `railtrack serve` (**client**, over iceoryx2). Both take the same
//! calls, so a host switches with the one line that opens the handle.
//!
//! Rules of the boundary: caller-owned buffers (lengths given by the wheel count of the
//! handshake), `int` status codes (`RAILTRACK_OK = 0`, negative on error) with the text of the
//! last error in a thread-local buffer ([`railtrack_last_error`]), and no panic ever crosses it
//! (every entry point catches and converts). A handle may be used by one thread at a time;
//! different handles are independent.

#![allow(clippy::missing_safety_doc)] // the safety contract of every function is in the header

use std::cell::RefCell;
use std::ffi::{c_char, c_int, CStr};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::time::Duration;

use crate::cosim::protocol::{coupling, flags, kind, status, Request, Response, MAX_WHEELS};
use crate::cosim::transport::{Link, TransportConfig, TransportKind, WaitMode};
use crate::cosim::Session;
use crate::scenario::Scenario;

/// Version of the C ABI (`RAILTRACK_ABI_VERSION` of the header).
pub const ABI_VERSION: u32 = 1;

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
/// An internal error was caught at the boundary.
pub const RAILTRACK_ERR_INTERNAL: c_int = -5;
/// A caller buffer is too small (the needed size is returned where the call says).
pub const RAILTRACK_ERR_BUFFER: c_int = -6;
/// Not available on this kind of handle.
pub const RAILTRACK_ERR_UNSUPPORTED: c_int = -7;

thread_local! {
    static LAST_ERROR: RefCell<String> = const { RefCell::new(String::new()) };
}

fn set_error(text: impl Into<String>) {
    LAST_ERROR.with(|e| *e.borrow_mut() = text.into());
}

/// Runs `f` with panics caught and errors turned into codes.
fn guard(f: impl FnOnce() -> Result<(), (c_int, String)>) -> c_int {
    match catch_unwind(AssertUnwindSafe(f)) {
        Ok(Ok(())) => RAILTRACK_OK,
        Ok(Err((code, text))) => {
            set_error(text);
            code
        }
        Err(_) => {
            set_error("internal error (caught at the C boundary)");
            RAILTRACK_ERR_INTERNAL
        }
    }
}

fn arg(text: impl Into<String>) -> (c_int, String) {
    (RAILTRACK_ERR_ARGUMENT, text.into())
}

enum Backend {
    Embedded(Box<Session>, Box<Response>),
    Client(Box<Link>),
}

/// The opaque handle of the header (`railtrack_t`).
pub struct Handle {
    backend: Backend,
    req: Box<Request>,
    n_wheels: usize,
    step_index: i64,
    dt_s: f64,
    theta: f64,
    length_m: f64,
    rails: [u8; MAX_WHEELS],
}

impl Handle {
    fn exchange(&mut self) -> Result<&Response, (c_int, String)> {
        let r: &Response = match &mut self.backend {
            Backend::Embedded(s, out) => {
                s.handle(&self.req, out);
                out
            }
            Backend::Client(link) => link
                .round_trip(&self.req)
                .map_err(|e| (RAILTRACK_ERR_TRANSPORT, e.to_string()))?,
        };
        if r.header.status != status::OK {
            return Err((
                RAILTRACK_ERR_REFUSED,
                format!("status {}: {}", r.header.status, r.message_str()),
            ));
        }
        Ok(r)
    }
}

unsafe fn slice<'a>(p: *const f64, n: usize, what: &str) -> Result<&'a [f64], (c_int, String)> {
    if p.is_null() {
        return Err(arg(format!("{what}: null pointer")));
    }
    // SAFETY: the caller passes `n` readable doubles (the header's contract).
    Ok(unsafe { std::slice::from_raw_parts(p, n) })
}

unsafe fn out<'a>(p: *mut f64, n: usize) -> Option<&'a mut [f64]> {
    // SAFETY: a non-null output points to `n` writable doubles (the header's contract).
    (!p.is_null()).then(|| unsafe { std::slice::from_raw_parts_mut(p, n) })
}

unsafe fn handle<'a>(h: *mut Handle) -> Result<&'a mut Handle, (c_int, String)> {
    if h.is_null() {
        return Err(arg("handle: null pointer"));
    }
    // SAFETY: a non-null handle comes from `railtrack_open_*` and is not yet closed.
    Ok(unsafe { &mut *h })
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

/// Copies the last error of this thread into `buf` (NUL-terminated, truncated to `len`) and
/// returns its full length in bytes (without the NUL).
#[no_mangle]
pub unsafe extern "C" fn railtrack_last_error(buf: *mut c_char, len: usize) -> usize {
    LAST_ERROR.with(|e| {
        let e = e.borrow();
        if !buf.is_null() && len > 0 {
            let n = e.len().min(len - 1);
            // SAFETY: `buf` has `len` writable bytes (the header's contract).
            unsafe {
                std::ptr::copy_nonoverlapping(e.as_ptr(), buf.cast::<u8>(), n);
                *buf.add(n) = 0;
            }
        }
        e.len()
    })
}

fn new_handle(backend: Backend, dt_s: f64, theta: f64, length_m: f64) -> *mut Handle {
    Box::into_raw(Box::new(Handle {
        backend,
        req: Box::new(Request::default()),
        n_wheels: 0,
        step_index: 0,
        dt_s,
        theta,
        length_m,
        rails: [0; MAX_WHEELS],
    }))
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
        let text = if scenario_toml.is_null() {
            None
        } else {
            // SAFETY: a NUL-terminated string (the header's contract).
            let s = unsafe { CStr::from_ptr(scenario_toml) };
            Some(
                s.to_str()
                    .map_err(|e| arg(format!("scenario_toml: not UTF-8: {e}")))?
                    .to_string(),
            )
        };
        let sc = Scenario::from_toml_layers(text.as_deref(), "scenario_toml", &[])
            .map_err(|e| (RAILTRACK_ERR_SCENARIO, e.to_string()))?;
        let session = Session::new(&sc, 0).map_err(|e| (RAILTRACK_ERR_SCENARIO, e.to_string()))?;
        let theta = crate::solver::integrator_of(&sc.solver)
            .coefficients(sc.solver.dt_s)
            .collocation;
        let h = new_handle(
            Backend::Embedded(Box::new(session), Box::default()),
            sc.solver.dt_s,
            theta,
            sc.track.modelled_length_m(),
        );
        // SAFETY: checked non-null above.
        unsafe { *out_handle = h };
        Ok(())
    })
}

/// Opens a client of `railtrack serve --instance <instance>` (busy-polling waits, `timeout_s`
/// for the server and every answer). Δt, θ and the track length are known after the handshake.
#[no_mangle]
pub unsafe extern "C" fn railtrack_open_client(
    instance: *const c_char,
    timeout_s: f64,
    out_handle: *mut *mut Handle,
) -> c_int {
    guard(|| {
        if out_handle.is_null() || instance.is_null() {
            return Err(arg("instance and out_handle must not be null"));
        }
        if !(timeout_s.is_finite() && timeout_s > 0.0 && timeout_s <= 3600.0) {
            return Err(arg(format!(
                "timeout_s = {timeout_s}: must be in (0, 3600] s"
            )));
        }
        // SAFETY: a NUL-terminated string (the header's contract).
        let name = unsafe { CStr::from_ptr(instance) }
            .to_str()
            .map_err(|e| arg(format!("instance: not UTF-8: {e}")))?;
        // SAFETY: checked non-null above.
        unsafe { open_client(name, &TransportConfig::iceoryx2(), timeout_s, out_handle) }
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
    guard(|| {
        if out_handle.is_null() || instance.is_null() || transport.is_null() {
            return Err(arg("instance, transport and out_handle must not be null"));
        }
        let text = |p: *const c_char, what: &str| -> Result<String, (c_int, String)> {
            // SAFETY: a NUL-terminated string (the header's contract).
            unsafe { CStr::from_ptr(p) }
                .to_str()
                .map(str::to_string)
                .map_err(|e| arg(format!("{what}: not UTF-8: {e}")))
        };
        let name = text(instance, "instance")?;
        let kind_name = text(transport, "transport")?;
        let kind = TransportKind::from_name(&kind_name).ok_or_else(|| {
            arg(format!(
                "transport = {kind_name:?}: expected \"iceoryx2\" or \"zenoh\""
            ))
        })?;
        let config = TransportConfig {
            kind,
            zenoh_config: if zenoh_config.is_null() {
                None
            } else {
                Some(text(zenoh_config, "zenoh_config")?.into())
            },
        };
        config.check().map_err(|e| arg(e.to_string()))?;
        // SAFETY: checked non-null above.
        unsafe { open_client(&name, &config, timeout_s, out_handle) }
    })
}

/// The body of the `railtrack_open_client*` functions.
///
/// # Safety
/// `out_handle` is a valid, non-null pointer.
unsafe fn open_client(
    name: &str,
    config: &TransportConfig,
    timeout_s: f64,
    out_handle: *mut *mut Handle,
) -> Result<(), (c_int, String)> {
    if !(timeout_s.is_finite() && timeout_s > 0.0 && timeout_s <= 3600.0) {
        return Err(arg(format!(
            "timeout_s = {timeout_s}: must be in (0, 3600] s"
        )));
    }
    let t = Duration::from_secs_f64(timeout_s);
    let link = Link::open(config, name, WaitMode::Busy, t)
        .map_err(|e| (RAILTRACK_ERR_TRANSPORT, e.to_string()))?;
    link.wait_for_server(t)
        .map_err(|e| (RAILTRACK_ERR_TRANSPORT, e.to_string()))?;
    let h = new_handle(
        Backend::Client(Box::new(link)),
        f64::NAN,
        f64::NAN,
        f64::NAN,
    );
    // SAFETY: the caller's contract.
    unsafe { *out_handle = h };
    Ok(())
}

/// Closes a handle (NULL is ignored). A client handle does not stop the server.
#[no_mangle]
pub unsafe extern "C" fn railtrack_close(h: *mut Handle) {
    if !h.is_null() {
        let _ = catch_unwind(AssertUnwindSafe(|| {
            // SAFETY: from `railtrack_open_*`, closed once.
            drop(unsafe { Box::from_raw(h) });
        }));
    }
}

/// Δt (s), the collocation fraction θ and the modelled track length (m); NaN for a client
/// before its handshake.
#[no_mangle]
pub unsafe extern "C" fn railtrack_info(
    h: *mut Handle,
    dt_s: *mut f64,
    theta: *mut f64,
    track_length_m: *mut f64,
) -> c_int {
    guard(|| {
        let h = unsafe { handle(h)? };
        for (p, v) in [
            (dt_s, h.dt_s),
            (theta, h.theta),
            (track_length_m, h.length_m),
        ] {
            if let Some(o) = unsafe { out(p, 1) } {
                o[0] = v;
            }
        }
        Ok(())
    })
}

/// Starts a session: `n_wheels` wheels at `x_m` (m) carrying `static_load_n` (N) in static
/// equilibrium, `coupling` 1 (the track solves the contact from wheel displacements) or 2
/// (the caller sends contact forces), Δt `dt_s` (must be the track's). Writes the rail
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
    guard(|| {
        let h = unsafe { handle(h)? };
        let n = n_wheels as usize;
        if !(1..=MAX_WHEELS).contains(&n) {
            return Err(arg(format!("n_wheels = {n}: must be in 1..={MAX_WHEELS}")));
        }
        let x = unsafe { slice(x_m, n, "x_m")? };
        let p = unsafe { slice(static_load_n, n, "static_load_n")? };
        let r = &mut h.req;
        **r = Request::default();
        r.header.kind = kind::HANDSHAKE;
        r.dt_s = dt_s;
        r.n_wheels = n_wheels;
        r.coupling = coupling_mode;
        for j in 0..n {
            r.wheels[j].x_end_m = x[j];
            r.wheels[j].static_load_n = p[j];
            r.wheels[j].radius_m = wheel_radius_m;
            r.wheels[j].rail = u32::from(h.rails[j]);
        }
        let resp = h.exchange()?;
        let (dt, th, len) = (resp.dt_s, resp.theta, resp.track_length_m);
        if let Some(o) = unsafe { out(rail_disp_m, n) } {
            for (j, v) in o.iter_mut().enumerate() {
                *v = resp.wheels[j].rail_disp_m;
            }
        }
        h.n_wheels = n;
        h.step_index = 0;
        (h.dt_s, h.theta, h.length_m) = (dt, th, len);
        Ok(())
    })
}

/// Sets the rail of the first `n` wheels for the next handshake (`rails[j]` 0 left or 1 right;
/// the others stay on rail 0). On a one-rail track every wheel is on rail 0.
#[no_mangle]
pub unsafe extern "C" fn railtrack_set_rails(h: *mut Handle, n: u32, rails: *const u8) -> c_int {
    guard(|| {
        let h = unsafe { handle(h)? };
        let n = n as usize;
        if n > MAX_WHEELS {
            return Err(arg(format!("n = {n}: must be in 0..={MAX_WHEELS}")));
        }
        if n > 0 && rails.is_null() {
            return Err(arg("rails: null pointer"));
        }
        // SAFETY: `n` readable bytes (the header's contract).
        let r = if n == 0 {
            &[][..]
        } else {
            unsafe { std::slice::from_raw_parts(rails, n) }
        };
        if let Some((j, &x)) = r.iter().enumerate().find(|(_, &x)| x > 1) {
            return Err(arg(format!(
                "rails[{j}] = {x}: must be 0 (left) or 1 (right)"
            )));
        }
        h.rails = [0; MAX_WHEELS];
        h.rails[..n].copy_from_slice(r);
        Ok(())
    })
}

/// The outputs of a step (every pointer may be NULL; lengths `n` or `n × n` row-major).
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
    guard(|| {
        let h = unsafe { handle(h)? };
        let n = h.n_wheels;
        if n == 0 {
            return Err((
                RAILTRACK_ERR_REFUSED,
                "no session: call railtrack_handshake first".into(),
            ));
        }
        let x = unsafe { slice(x_m, n, "x_m")? };
        let xe = unsafe { slice(x_end_m, n, "x_end_m")? };
        let inp = unsafe { slice(input, n, "input")? };
        let irr = if irregularity_m.is_null() {
            None
        } else {
            Some(unsafe { slice(irregularity_m, n, "irregularity_m")? })
        };
        let nx = if step_flags & flags::PREPARE_NEXT != 0 {
            Some(unsafe { slice(next_x_m, n, "next_x_m")? })
        } else {
            None
        };
        let force = h.req.coupling == coupling::FORCE;
        let k = h.step_index;
        let r = &mut h.req;
        r.header.kind = kind::STEP;
        r.header.flags = step_flags;
        r.header.step_index = k;
        r.header.time_s = k as f64 * h.dt_s;
        r.header.sequence += 1;
        r.n_wheels = n as u32;
        for j in 0..n {
            let w = &mut r.wheels[j];
            w.x_m = x[j];
            w.x_end_m = xe[j];
            if force {
                w.force_n = inp[j];
            } else {
                w.disp_m = inp[j];
                w.irregularity_m = irr.map_or(0.0, |v| v[j]);
            }
            w.next_x_m = nx.map_or(0.0, |v| v[j]);
        }
        let tentative = step_flags & flags::TENTATIVE != 0;
        let resp = h.exchange()?;
        if !outputs.is_null() {
            // SAFETY: a non-null pointer to a `StepOutputs` (the header's contract).
            let o = unsafe { &*outputs };
            let per = |p: *mut f64, f: &dyn Fn(usize) -> f64| {
                if let Some(v) = unsafe { out(p, n) } {
                    for (j, x) in v.iter_mut().enumerate() {
                        *x = f(j);
                    }
                }
            };
            per(o.contact_force_n, &|j| resp.wheels[j].contact_force_n);
            per(o.rail_disp_m, &|j| resp.wheels[j].rail_disp_m);
            per(o.w_free_m, &|j| resp.wheels[j].w_free_m);
            per(o.next_w_free_m, &|j| resp.wheels[j].next_w_free_m);
            if let Some(v) = unsafe { out(o.compliance, n * n) } {
                v.copy_from_slice(&resp.compliance[..n * n]);
            }
            if let Some(v) = unsafe { out(o.next_compliance, n * n) } {
                v.copy_from_slice(&resp.next_compliance[..n * n]);
            }
        }
        if !tentative {
            h.step_index += 1;
        }
        Ok(())
    })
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
    guard(|| {
        let h = unsafe { handle(h)? };
        if len.is_null() {
            return Err(arg("len: null pointer"));
        }
        let Backend::Embedded(s, _) = &h.backend else {
            return Err((
                RAILTRACK_ERR_UNSUPPORTED,
                "in-memory checkpoints are for embedded handles".into(),
            ));
        };
        let mut bytes = s
            .checkpoint_bytes()
            .map_err(|e| (RAILTRACK_ERR_INTERNAL, e))?;
        // The handle's own step counter travels with it.
        bytes.extend_from_slice(&h.step_index.to_le_bytes());
        bytes.extend_from_slice(&(h.n_wheels as u64).to_le_bytes());
        bytes.extend_from_slice(&u64::from(h.req.coupling).to_le_bytes());
        // SAFETY: checked non-null.
        unsafe { *len = bytes.len() };
        if buf.is_null() || cap < bytes.len() {
            return Err((
                RAILTRACK_ERR_BUFFER,
                format!("buffer of {cap} bytes; {} needed", bytes.len()),
            ));
        }
        // SAFETY: `buf` has `cap ≥ bytes.len()` writable bytes.
        unsafe { std::ptr::copy_nonoverlapping(bytes.as_ptr(), buf, bytes.len()) };
        Ok(())
    })
}

/// Restores a state written by [`railtrack_checkpoint`] (embedded handles); nothing changes
/// when it is refused.
#[no_mangle]
pub unsafe extern "C" fn railtrack_restore(h: *mut Handle, buf: *const u8, len: usize) -> c_int {
    guard(|| {
        let h = unsafe { handle(h)? };
        if buf.is_null() || len < 24 {
            return Err(arg("buf: null or shorter than a checkpoint"));
        }
        // SAFETY: `buf` has `len` readable bytes.
        let bytes = unsafe { std::slice::from_raw_parts(buf, len) };
        let (body, tail) = bytes.split_at(len - 24);
        let word = |i: usize| {
            let mut w = [0u8; 8];
            w.copy_from_slice(&tail[8 * i..8 * i + 8]);
            w
        };
        let step = i64::from_le_bytes(word(0));
        let n = u64::from_le_bytes(word(1)) as usize;
        let coupling_mode = u64::from_le_bytes(word(2)) as u32;
        let Backend::Embedded(s, _) = &mut h.backend else {
            return Err((
                RAILTRACK_ERR_UNSUPPORTED,
                "in-memory checkpoints are for embedded handles".into(),
            ));
        };
        s.restore_bytes(body)
            .map_err(|e| (RAILTRACK_ERR_REFUSED, e))?;
        h.step_index = step;
        h.n_wheels = n;
        h.req.coupling = coupling_mode;
        Ok(())
    })
}

/// Back to the state of the handshake.
#[no_mangle]
pub unsafe extern "C" fn railtrack_reset(h: *mut Handle) -> c_int {
    guard(|| {
        let h = unsafe { handle(h)? };
        h.req.header.kind = kind::RESET;
        h.exchange()?;
        h.step_index = 0;
        Ok(())
    })
}

/// A round trip without effect (checks the server is there).
#[no_mangle]
pub unsafe extern "C" fn railtrack_ping(h: *mut Handle) -> c_int {
    guard(|| {
        let h = unsafe { handle(h)? };
        h.req.header.kind = kind::PING;
        h.exchange()?;
        Ok(())
    })
}

/// Asks the server to stop (client handles; embedded handles: no effect).
#[no_mangle]
pub unsafe extern "C" fn railtrack_shutdown(h: *mut Handle) -> c_int {
    guard(|| {
        let h = unsafe { handle(h)? };
        if let Backend::Client(_) = h.backend {
            h.req.header.kind = kind::SHUTDOWN;
            h.exchange()?;
        }
        Ok(())
    })
}

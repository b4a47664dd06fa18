//! Wire types of the co-simulation protocol (version [`PROTOCOL_VERSION`]).
//!
//! Every type is `#[repr(C)]`, fixed-size, made of `f64`, `u32`, `i32`, `i64`, `u64` and `u8`
//! only, and mirrored field by field in `interfaces/railtrack_cosim.h`; the explicit type names
//! let clients in other languages open the same iceoryx2 services. `interfaces/PROTOCOL.md` is
//! the reference for the meaning of every field. Units are SI; vertical quantities are downward
//! positive; contact forces compressive positive.

use iceoryx2::prelude::ZeroCopySend;

/// Protocol version carried in every header; a server refuses any other.
pub const PROTOCOL_VERSION: u32 = 2;
/// Wheels per message.
pub const MAX_WHEELS: usize = 64;
/// Probes per response.
pub const MAX_PROBES: usize = crate::model::MAX_COSIM_PROBES;
/// Bytes of the UTF-8 status message of a response (NUL-terminated).
pub const MESSAGE_LEN: usize = 160;
/// Bytes of the checkpoint path of a request (NUL-terminated UTF-8).
pub const PATH_LEN: usize = 256;

/// iceoryx2 type name of [`Request`].
pub const REQUEST_TYPE_NAME: &str = "railtrack_cosim_request_v2";
/// iceoryx2 type name of [`Response`].
pub const RESPONSE_TYPE_NAME: &str = "railtrack_cosim_response_v2";

/// Service names of an instance: `railtrack/<instance>/request` (client → server),
/// `…/response` (server → client), and the event services `…/request_event` and
/// `…/response_event` used by blocking waits.
#[must_use]
pub fn service_names(instance: &str) -> [String; 4] {
    [
        format!("railtrack/{instance}/request"),
        format!("railtrack/{instance}/response"),
        format!("railtrack/{instance}/request_event"),
        format!("railtrack/{instance}/response_event"),
    ]
}

/// The first four bytes of a message packed for the zenoh transport
/// (`cosim::zenoh_link::pack`, feature `zenoh`; PROTOCOL.md, "Over zenoh").
pub const ZENOH_PACK_MAGIC: [u8; 4] = *b"RTZ1";

/// Request kinds (`Header::kind`).
pub mod kind {
    /// Opens a session: Δt, wheels, coupling; answered with the accepted parameters.
    pub const HANDSHAKE: u32 = 1;
    /// One time step from `step_index` to `step_index + 1`.
    pub const STEP: u32 = 2;
    /// Back to the initial static equilibrium of the handshake, step 0.
    pub const RESET: u32 = 3;
    /// Writes the full solver state to `Request::path`.
    pub const CHECKPOINT: u32 = 4;
    /// Reads the full solver state from `Request::path`.
    pub const RESTORE: u32 = 5;
    /// Ends the session; the server answers, then exits.
    pub const SHUTDOWN: u32 = 6;
    /// Answered at once without solver work, in any state (liveness, transport latency).
    pub const PING: u32 = 7;
    /// End the session (the owner only); the server keeps serving and accepts a new handshake.
    pub const RELEASE: u32 = 8;
}

/// Coupling modes (`Request::coupling`, fixed by the handshake).
pub mod coupling {
    /// The client sends each wheel's displacement at the collocation time; the server owns the
    /// contact law and returns the contact force.
    pub const DISPLACEMENT: u32 = 1;
    /// The client sends the contact forces; the server returns the rail response.
    pub const FORCE: u32 = 2;
}

/// Request flags (`Header::flags`, bit set).
pub mod flags {
    /// Solve the step from the last committed state without committing it; the same
    /// `step_index` may be sent again (rollback), until a request without this flag commits.
    pub const TENTATIVE: u32 = 1;
    /// After the step, also return `next_w_free_m` and `next_compliance` for the wheels at
    /// `Wheel::next_x_m` (the collocation positions of the following step).
    pub const PREPARE_NEXT: u32 = 2;
}

/// Contact laws (`Request::contact_model`).
pub mod contact_model {
    /// The scenario's law (`contact.model` of the server's scenario).
    pub const SCENARIO: u32 = 0;
    /// Linear unilateral spring `Q = k δ` for `δ > 0`; `contact_parameter` = k in N/m.
    pub const LINEAR: u32 = 1;
    /// Hertz `Q = (δ/G)^{3/2}` for `δ > 0`; `contact_parameter` = G in m/N^{2/3}.
    pub const HERTZ: u32 = 2;
}

/// Wait strategies (`Request::wait`, `Response::wait`): how each side waits for the other.
pub mod wait {
    /// Busy-poll the subscriber (lowest latency, one core busy).
    pub const BUSY: u32 = 0;
    /// Busy-poll for a while, then block on the event service.
    pub const SPIN: u32 = 1;
    /// Block on the event service.
    pub const BLOCK: u32 = 2;
}

/// Status codes (`Header::status` of a response).
pub mod status {
    /// Success.
    pub const OK: i32 = 0;
    /// Protocol version not supported.
    pub const VERSION_MISMATCH: i32 = 1;
    /// A step or other request before a successful handshake.
    pub const NOT_CONNECTED: i32 = 2;
    /// `step_index` is not the server's current step.
    pub const OUT_OF_SEQUENCE: i32 = 3;
    /// A value is NaN, infinite or out of its allowed range.
    pub const INVALID_VALUE: i32 = 4;
    /// More wheels than [`super::MAX_WHEELS`], or a count different from the handshake's.
    pub const WHEEL_COUNT: i32 = 5;
    /// A wheel position is outside the track.
    pub const OFF_TRACK: i32 = 6;
    /// Δt differs from the server's `solver.dt_s`, or `time_s` from `step_index · Δt`.
    pub const DT_MISMATCH: i32 = 7;
    /// Unknown request kind or coupling mode.
    pub const UNKNOWN_KIND: i32 = 8;
    /// The contact solve did not converge.
    pub const CONTACT_FAILED: i32 = 9;
    /// Checkpoint file could not be written or read, or does not match this session.
    pub const CHECKPOINT_FAILED: i32 = 10;
    /// A handshake while another live client owns the session.
    pub const BUSY: i32 = 11;
    /// A request (other than PING) from a client that does not own the session.
    pub const NOT_OWNER: i32 = 12;
}

/// Common header of requests and responses.
#[derive(
    Debug, Clone, Copy, PartialEq, Default, ZeroCopySend, bytemuck::Pod, bytemuck::Zeroable,
)]
#[type_name("railtrack_cosim_header_v2")]
#[repr(C)]
pub struct Header {
    /// [`PROTOCOL_VERSION`].
    pub version: u32,
    /// Request kind ([`kind`]); a response echoes it.
    pub kind: u32,
    /// Client-chosen sequence number; a response echoes it.
    pub sequence: u64,
    /// Step index: a request steps from `step_index` to `step_index + 1`; a response carries the
    /// index of the state it describes.
    pub step_index: i64,
    /// Time of the state at `step_index`, s (request: `step_index · Δt`).
    pub time_s: f64,
    /// Request: [`flags`]. Response: 0.
    pub flags: u32,
    /// Response: [`status`]. Request: 0.
    pub status: i32,
}

/// Per-wheel input.
#[derive(
    Debug, Clone, Copy, PartialEq, Default, ZeroCopySend, bytemuck::Pod, bytemuck::Zeroable,
)]
#[type_name("railtrack_cosim_wheel_input_v2")]
#[repr(C)]
pub struct WheelInput {
    /// Position along the track at the collocation time `t + θΔt`, m.
    pub x_m: f64,
    /// Position at the end of the step `t + Δt`, m (where the rail state is reported).
    pub x_end_m: f64,
    /// Wheel displacement at the collocation time, m (displacement coupling).
    pub disp_m: f64,
    /// Wheel velocity at the collocation time, m/s (reported back; the contact laws are
    /// elastic).
    pub vel_m_s: f64,
    /// Contact force at the collocation time, N (force coupling).
    pub force_n: f64,
    /// Irregularity of the wheel under the contact (e.g. flat depth) at the collocation time, m.
    pub irregularity_m: f64,
    /// Collocation position of the next step, m (with [`flags::PREPARE_NEXT`]).
    pub next_x_m: f64,
    /// Handshake only: static wheel load, N, for the initial equilibrium at `x_end_m`.
    pub static_load_n: f64,
    /// Handshake only: wheel radius, m.
    pub radius_m: f64,
    /// Handshake: the rail the wheel runs on (0 left, 1 right; 0 on a one-rail track); fixed
    /// for the session.
    pub rail: u32,
    /// Zero.
    pub reserved: u32,
}

/// Client → server.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend, bytemuck::Pod, bytemuck::Zeroable)]
#[type_name("railtrack_cosim_request_v2")]
#[repr(C)]
pub struct Request {
    /// Header.
    pub header: Header,
    /// Handshake: time step, s (must equal the server's `solver.dt_s`).
    pub dt_s: f64,
    /// Handshake: contact-law parameter (see [`contact_model`]; 0 = the scenario's value).
    pub contact_parameter: f64,
    /// Number of wheels used in `wheels` (≤ [`MAX_WHEELS`]; fixed by the handshake).
    pub n_wheels: u32,
    /// Handshake: [`coupling`] mode.
    pub coupling: u32,
    /// Handshake: [`contact_model`].
    pub contact_model: u32,
    /// Handshake: how the client waits ([`wait`]); the server notifies only blocking clients.
    pub wait: u32,
    /// Wheels.
    pub wheels: [WheelInput; MAX_WHEELS],
    /// Checkpoint/restore: file path, NUL-terminated UTF-8.
    pub path: [u8; PATH_LEN],
}

impl Default for Request {
    fn default() -> Self {
        Self {
            header: Header {
                version: PROTOCOL_VERSION,
                ..Header::default()
            },
            dt_s: 0.0,
            contact_parameter: 0.0,
            n_wheels: 0,
            coupling: coupling::DISPLACEMENT,
            contact_model: contact_model::SCENARIO,
            wait: wait::BUSY,
            wheels: [WheelInput::default(); MAX_WHEELS],
            path: [0; PATH_LEN],
        }
    }
}

/// Per-wheel output.
#[derive(
    Debug, Clone, Copy, PartialEq, Default, ZeroCopySend, bytemuck::Pod, bytemuck::Zeroable,
)]
#[type_name("railtrack_cosim_wheel_output_v2")]
#[repr(C)]
pub struct WheelOutput {
    /// Contact force at the collocation time, N.
    pub contact_force_n: f64,
    /// Penetration `δ` at the collocation time, m (displacement coupling; else 0).
    pub penetration_m: f64,
    /// Rail displacement under the wheel at the collocation time, `w_free + H Q`, m.
    pub rail_disp_colloc_m: f64,
    /// Rail displacement under the wheel at the end of the step (at `x_end_m`), m.
    pub rail_disp_m: f64,
    /// Rail velocity there, m/s.
    pub rail_vel_m_s: f64,
    /// Rail acceleration there, m/s².
    pub rail_acc_m_s2: f64,
    /// Contact-free rail displacement under the wheel at the collocation time, m.
    pub w_free_m: f64,
    /// `w_free_m` of the next step (with [`flags::PREPARE_NEXT`]), m.
    pub next_w_free_m: f64,
    /// The rail's irregularity (rail profile, joints, corrugation of the server's scenario) on
    /// the wheel's rail at its collocation position `x_m` (handshake: at `x_end_m`), m.
    pub rail_irregularity_m: f64,
    /// The same at `next_x_m` (with [`flags::PREPARE_NEXT`]), m.
    pub next_rail_irregularity_m: f64,
}

/// States at one probe (rail at `x_m`, the sleeper nearest to it), at the end of the step.
#[derive(
    Debug, Clone, Copy, PartialEq, Default, ZeroCopySend, bytemuck::Pod, bytemuck::Zeroable,
)]
#[type_name("railtrack_cosim_probe_v2")]
#[repr(C)]
pub struct ProbeOutput {
    /// Probe position, m.
    pub x_m: f64,
    /// Rail displacement, m.
    pub rail_disp_m: f64,
    /// Rail velocity, m/s.
    pub rail_vel_m_s: f64,
    /// Rail acceleration, m/s².
    pub rail_acc_m_s2: f64,
    /// Sleeper displacement, m.
    pub sleeper_disp_m: f64,
    /// Sleeper velocity, m/s.
    pub sleeper_vel_m_s: f64,
    /// Sleeper acceleration, m/s².
    pub sleeper_acc_m_s2: f64,
    /// The probe's rail (0 or 1); sleeper values are those of that rail's seat.
    pub rail: u32,
    /// Zero.
    pub reserved: u32,
}

/// Server → client.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend, bytemuck::Pod, bytemuck::Zeroable)]
#[type_name("railtrack_cosim_response_v2")]
#[repr(C)]
pub struct Response {
    /// Header (echoes kind and sequence; `status`; the step index and time of the state).
    pub header: Header,
    /// Accepted time step, s.
    pub dt_s: f64,
    /// Collocation fraction θ of the server's integrator (1 for Newmark).
    pub theta: f64,
    /// Modelled track length, m.
    pub track_length_m: f64,
    /// Number of track DOFs.
    pub n_dof: u32,
    /// Number of wheels in `wheels`.
    pub n_wheels: u32,
    /// Number of probes in `probes`.
    pub n_probes: u32,
    /// How the server waits ([`wait`]); the client notifies only a blocking server.
    pub wait: u32,
    /// Wheels.
    pub wheels: [WheelOutput; MAX_WHEELS],
    /// Rail compliance under the wheels at the collocation time, row-major
    /// `n_wheels × n_wheels` in the first entries, m/N: `w = w_free + H Q`.
    pub compliance: [f64; MAX_WHEELS * MAX_WHEELS],
    /// The compliance of the next step (with [`flags::PREPARE_NEXT`]).
    pub next_compliance: [f64; MAX_WHEELS * MAX_WHEELS],
    /// Probes.
    pub probes: [ProbeOutput; MAX_PROBES],
    /// Status text, NUL-terminated UTF-8 (empty on success).
    pub message: [u8; MESSAGE_LEN],
}

impl Default for Response {
    fn default() -> Self {
        Self {
            header: Header {
                version: PROTOCOL_VERSION,
                ..Header::default()
            },
            dt_s: 0.0,
            theta: 0.0,
            track_length_m: 0.0,
            n_dof: 0,
            n_wheels: 0,
            n_probes: 0,
            wait: wait::BUSY,
            wheels: [WheelOutput::default(); MAX_WHEELS],
            compliance: [0.0; MAX_WHEELS * MAX_WHEELS],
            next_compliance: [0.0; MAX_WHEELS * MAX_WHEELS],
            probes: [ProbeOutput::default(); MAX_PROBES],
            message: [0; MESSAGE_LEN],
        }
    }
}

impl Response {
    /// The status message as text.
    #[must_use]
    pub fn message_str(&self) -> &str {
        c_str(&self.message)
    }

    /// Sets the status message (truncated at a character boundary to fit).
    pub fn set_message(&mut self, text: &str) {
        write_c_str(&mut self.message, text);
    }
}

impl Request {
    /// The checkpoint path as text.
    #[must_use]
    pub fn path_str(&self) -> &str {
        c_str(&self.path)
    }

    /// Sets the checkpoint path.
    ///
    /// # Errors
    /// If it does not fit in [`PATH_LEN`] − 1 bytes.
    pub fn set_path(&mut self, path: &str) -> Result<(), String> {
        if path.len() >= PATH_LEN {
            return Err(format!(
                "checkpoint path is {} bytes; at most {} fit",
                path.len(),
                PATH_LEN - 1
            ));
        }
        write_c_str(&mut self.path, path);
        Ok(())
    }
}

fn c_str(bytes: &[u8]) -> &str {
    let end = bytes.iter().position(|&b| b == 0).unwrap_or(bytes.len());
    match std::str::from_utf8(&bytes[..end]) {
        Ok(s) => s,
        Err(e) => std::str::from_utf8(&bytes[..e.valid_up_to()]).unwrap_or(""),
    }
}

fn write_c_str(buf: &mut [u8], text: &str) {
    let mut n = text.len().min(buf.len() - 1);
    while !text.is_char_boundary(n) {
        n -= 1;
    }
    buf[..n].copy_from_slice(&text.as_bytes()[..n]);
    buf[n..].fill(0);
}

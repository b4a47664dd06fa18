//! The co-simulation protocol (version [`PROTOCOL_VERSION`]): its constants, the records of a
//! message, and the in-memory [`Request`] and [`Response`] that both sides fill and read.
//!
//! A message on the wire is a sequence of 8-byte [`Word`]s sized to its content: a fixed
//! 64-byte [`MessageHeader`] with the counts, then the sections those counts announce
//! ([`HandshakeParams`], [`SessionInfo`], [`HandshakeWheel`], [`StepWheel`], [`WheelOutput`],
//! the compliance matrices, [`ProbeOutput`], the text). [`super::message`] encodes and
//! decodes them. Every record is `#[repr(C)]`, made of `f64`, `u32`, `i32`, `i64` and `u64`
//! only, and mirrored field by field in `interfaces/railtrack_cosim.h`. `interfaces/PROTOCOL.md`
//! is the reference for the meaning of every field. Units are SI; vertical quantities are
//! downward positive; contact forces compressive positive.

use iceoryx2::prelude::ZeroCopySend;

/// Protocol version carried in every header; a server refuses any other.
pub const PROTOCOL_VERSION: u32 = 3;
/// Most wheels of a session.
pub const MAX_WHEELS: usize = 64;
/// Most probes of a response.
pub const MAX_PROBES: usize = crate::scenario::model::MAX_COSIM_PROBES;
/// Most bytes of a response's status text + 1 (the in-memory form is NUL-terminated; the wire
/// carries `text_len` bytes without the NUL).
pub const MESSAGE_LEN: usize = 1024;
/// Most bytes of a request's checkpoint path + 1 (as [`MESSAGE_LEN`]).
pub const PATH_LEN: usize = 4096;

/// Bytes of a [`Word`], the element of every message: sections start at multiples of it.
pub const WORD_BYTES: usize = 8;
/// iceoryx2 type name of the message element [`Word`] (slice payload `[Word]`).
pub const WORD_TYPE_NAME: &str = "railtrack_cosim_v3";
/// Most bytes of a request: header, handshake parameters, [`MAX_WHEELS`] handshake wheels
/// (the larger per-wheel record is the step's) with their lateral inputs, and a path.
pub const MAX_REQUEST_BYTES: usize = HEADER_BYTES
    + std::mem::size_of::<HandshakeParams>()
    + MAX_WHEELS * (std::mem::size_of::<StepWheel>() + std::mem::size_of::<LateralInput>())
    + PATH_LEN;
/// Most bytes of a response: header, session information, [`MAX_WHEELS`] wheels with their
/// lateral outputs, six `n × n` matrices (a prepared answer of a lateral session),
/// [`MAX_PROBES`] probes with their lateral and structure values, and a status text.
pub const MAX_RESPONSE_BYTES: usize = HEADER_BYTES
    + std::mem::size_of::<SessionInfo>()
    + MAX_WHEELS * (std::mem::size_of::<WheelOutput>() + std::mem::size_of::<LateralOutput>())
    + 6 * MAX_WHEELS * MAX_WHEELS * 8
    + MAX_PROBES
        * (std::mem::size_of::<ProbeOutput>()
            + std::mem::size_of::<ProbeLateral>()
            + std::mem::size_of::<ProbeStructure>())
    + MESSAGE_LEN;
/// Bytes of the [`MessageHeader`].
pub const HEADER_BYTES: usize = std::mem::size_of::<MessageHeader>();

/// Service names of an instance: `railtrack/<instance>/v3/request` (every client → server)
/// and its event service `…/v3/request_event` (wakes a blocking server). Each client's answers
/// come on its own services ([`answer_service_names`]).
#[must_use]
pub fn service_names(instance: &str) -> [String; 2] {
    [
        format!("railtrack/{instance}/v3/request"),
        format!("railtrack/{instance}/v3/request_event"),
    ]
}

/// The names of a client's answer services: the response service and its event service,
/// suffixed with the 32 lowercase hex digits of the client's request publisher id.
#[must_use]
pub fn answer_service_names(instance: &str, client: u128) -> [String; 2] {
    [
        format!("railtrack/{instance}/v3/response/{client:032x}"),
        format!("railtrack/{instance}/v3/response_event/{client:032x}"),
    ]
}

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
    /// A lateral session on the 3-D track (`track.model = "3d"`): a handshake with this flag
    /// opens one, and every step of it carries it. Requests then carry a [`super::LateralInput`]
    /// per wheel after the wheel records, and every successful answer has the flag and carries
    /// a [`super::LateralOutput`] per wheel, the lateral compliance blocks and a
    /// [`super::ProbeLateral`] per probe (PROTOCOL.md, "The 3-D track").
    pub const LATERAL: u32 = 4;
    /// Response only: the server's track has a bridge deck or a slab, and every successful
    /// answer carries a [`super::ProbeStructure`] per probe after the probe records (and
    /// their lateral values): the structure under the probe (PROTOCOL.md, "Bridges and slab
    /// track"). A request's bit is ignored.
    pub const STRUCTURE: u32 = 8;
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
    /// The message's length does not match its header's counts, or a section is malformed
    /// (a text that is not UTF-8, a count beyond its maximum).
    pub const MALFORMED: i32 = 13;
}

/// Integrator codes (`SessionInfo::integrator`, `Response::integrator`): the track's
/// [`crate::track::integrator_code`].
pub use crate::track::integrator_code as integrator;

/// The element of every message: 8 bytes (a message is a slice `[Word]`, 8-byte aligned, of
/// the length its [`MessageHeader`] announces).
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Default, ZeroCopySend, bytemuck::Pod, bytemuck::Zeroable,
)]
#[type_name("railtrack_cosim_v3")]
#[repr(C)]
pub struct Word {
    /// The 8 bytes, in the sender's (native) byte order.
    pub bits: u64,
}

/// The first 64 bytes of every message: what it is and how long each of its sections is.
#[derive(Debug, Clone, Copy, PartialEq, Default, bytemuck::Pod, bytemuck::Zeroable)]
#[repr(C)]
pub struct MessageHeader {
    /// [`PROTOCOL_VERSION`].
    pub version: u32,
    /// Request kind ([`kind`]); a response echoes it.
    pub kind: u32,
    /// Client-chosen sequence number; a response echoes it.
    pub sequence: u64,
    /// Request: steps from `step_index` to `step_index + 1`. Response: the index of the state
    /// it describes.
    pub step_index: i64,
    /// Time of the state at `step_index`, s (request: `step_index · Δt`).
    pub time_s: f64,
    /// Request: [`flags`]. Response: [`flags::PREPARE_NEXT`] when it carries the next step's
    /// values (`next_*`, the second matrix), [`flags::LATERAL`] when it carries the lateral
    /// sections, else 0.
    pub flags: u32,
    /// Response: [`status`]. Request: 0.
    pub status: i32,
    /// Wheel records that follow (request: handshake or step wheels; response: wheel outputs).
    pub n_wheels: u32,
    /// Response: probe records that follow. Request: 0.
    pub n_probes: u32,
    /// Response: `n_wheels × n_wheels` matrices that follow (0; 1: the compliance; 2: and the
    /// next step's; a lateral session's answer 3 or 6: then `H_QY`, `H_YY` and the next step's
    /// `H_QY`, `H_YY`). Request: 0.
    pub n_matrices: u32,
    /// Bytes of UTF-8 text at the end (request: checkpoint path; response: status text),
    /// without a NUL, zero-padded to a multiple of 8.
    pub text_len: u32,
    /// How the sender waits ([`wait`]): the receiver wakes it only if it may block.
    pub wait: u32,
    /// Zero.
    pub reserved: u32,
}

/// After the header of a HANDSHAKE request: the session's parameters.
#[derive(Debug, Clone, Copy, PartialEq, Default, bytemuck::Pod, bytemuck::Zeroable)]
#[repr(C)]
pub struct HandshakeParams {
    /// Time step, s (must equal the server's `solver.dt_s`).
    pub dt_s: f64,
    /// Contact-law parameter (see [`contact_model`]; 0 = the scenario's value).
    pub contact_parameter: f64,
    /// [`coupling`] mode.
    pub coupling: u32,
    /// [`contact_model`].
    pub contact_model: u32,
    /// Zero.
    pub reserved: [u32; 2],
}

/// One wheel of a HANDSHAKE request.
#[derive(Debug, Clone, Copy, PartialEq, Default, bytemuck::Pod, bytemuck::Zeroable)]
#[repr(C)]
pub struct HandshakeWheel {
    /// Position at step 0 (where the static equilibrium is computed), m.
    pub x_m: f64,
    /// Collocation position of step 0, m (with [`flags::PREPARE_NEXT`]).
    pub next_x_m: f64,
    /// Static wheel load, N.
    pub static_load_n: f64,
    /// Wheel radius, m.
    pub radius_m: f64,
    /// The rail the wheel runs on (0 left, 1 right; 0 on a one-rail track).
    pub rail: u32,
    /// Zero.
    pub reserved: u32,
}

/// One wheel of a STEP request.
#[derive(Debug, Clone, Copy, PartialEq, Default, bytemuck::Pod, bytemuck::Zeroable)]
#[repr(C)]
pub struct StepWheel {
    /// Position at the collocation time `t + θΔt`, m.
    pub x_m: f64,
    /// Position at the end of the step `t + Δt`, m (where the rail state is reported).
    pub x_end_m: f64,
    /// Wheel displacement at the collocation time, m (displacement coupling; else 0).
    pub disp_m: f64,
    /// Wheel velocity at the collocation time, m/s (reported back; the contact laws are
    /// elastic).
    pub vel_m_s: f64,
    /// Contact force at the collocation time, N (force coupling; else 0).
    pub force_n: f64,
    /// Irregularity of the wheel under the contact (e.g. flat depth) at the collocation time, m
    /// (displacement coupling; else 0).
    pub irregularity_m: f64,
    /// Collocation position of the next step, m (with [`flags::PREPARE_NEXT`]; else 0).
    pub next_x_m: f64,
}

/// One wheel's lateral input of a HANDSHAKE or STEP request of a lateral session (after the
/// wheel records, in the same order).
#[derive(Debug, Clone, Copy, PartialEq, Default, bytemuck::Pod, bytemuck::Zeroable)]
#[repr(C)]
pub struct LateralInput {
    /// Lateral force of the wheel on its rail at the collocation time (handshake: static), N,
    /// positive from rail 0 towards rail 1 on both rails, acting on the running surface.
    pub lateral_force_n: f64,
    /// Contact offset `e` of the contact point from the rail's centre line on the running
    /// surface, m, positive towards rail 1 (|e| ≤ 0.05 m).
    pub contact_offset_m: f64,
}

/// After the header of a successful HANDSHAKE or PING response: the track's parameters.
#[derive(Debug, Clone, Copy, PartialEq, Default, bytemuck::Pod, bytemuck::Zeroable)]
#[repr(C)]
pub struct SessionInfo {
    /// Accepted time step, s.
    pub dt_s: f64,
    /// Modelled track length, m.
    pub track_length_m: f64,
    /// Collocation fraction θ (Wilson-θ's θ; 1 for the other schemes).
    pub theta: f64,
    /// Newmark β of the scheme.
    pub beta: f64,
    /// Newmark γ of the scheme.
    pub gamma: f64,
    /// Generalized-α `α_m` (Chung–Hulbert form: inertia at `t + (1 − α_m)Δt`); 0 for
    /// Wilson-θ, Newmark and HHT-α.
    pub alpha_m: f64,
    /// Generalized-α `α_f` (forces at `t + (1 − α_f)Δt`); HHT-α: −α; else 0.
    pub alpha_f: f64,
    /// Number of track DOFs.
    pub n_dof: u32,
    /// The scheme ([`integrator`]).
    pub integrator: u32,
}

/// Per-wheel output.
#[derive(Debug, Clone, Copy, PartialEq, Default, bytemuck::Pod, bytemuck::Zeroable)]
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
    /// the wheel's rail at its collocation position `x_m` (handshake: at its position), m.
    pub rail_irregularity_m: f64,
    /// The same at `next_x_m` (with [`flags::PREPARE_NEXT`]), m.
    pub next_rail_irregularity_m: f64,
    /// The same at the step's end `x_end_m` (handshake: at its position), m: with Wilson-θ
    /// (θ > 1) the contact force at `t + Δt` is the law applied there.
    pub rail_irregularity_end_m: f64,
}

/// One wheel's lateral output in an answer of a lateral session (after the wheel outputs, in
/// the same order). Lateral displacements are those of the running surface, `v + h φ`, from
/// rail 0 towards rail 1; roll is about the rail's axis, positive turning the head towards
/// rail 1.
#[derive(Debug, Clone, Copy, PartialEq, Default, bytemuck::Pod, bytemuck::Zeroable)]
#[repr(C)]
pub struct LateralOutput {
    /// Lateral displacement under the wheel at the collocation time, m:
    /// `lat_free_m + H_YY Y + H_QYᵀ Q`.
    pub rail_lat_disp_colloc_m: f64,
    /// The same without any wheel force, m.
    pub lat_free_m: f64,
    /// Its velocity without any wheel force, m/s; with forces the velocity is
    /// `lat_vel_free_m_s + c (rail_lat_disp_colloc_m − lat_free_m)`, `c = γ/(β θ Δt)` of the
    /// handshake answer.
    pub lat_vel_free_m_s: f64,
    /// Roll of the rail under the wheel at the collocation time, rad.
    pub rail_roll_colloc_rad: f64,
    /// Lateral displacement under the wheel at the end of the step (at `x_end_m`), m.
    pub rail_lat_disp_m: f64,
    /// Its velocity there, m/s.
    pub rail_lat_vel_m_s: f64,
    /// Roll of the rail there, rad.
    pub rail_roll_rad: f64,
    /// Its rate, rad/s.
    pub rail_roll_rate_rad_s: f64,
    /// `lat_free_m` of the next step (with [`flags::PREPARE_NEXT`]), m.
    pub next_lat_free_m: f64,
    /// `lat_vel_free_m_s` of the next step (with [`flags::PREPARE_NEXT`]), m/s.
    pub next_lat_vel_free_m_s: f64,
}

/// The lateral motion at one probe in an answer of a lateral session (after the probe
/// records, in the same order), at the end of the step.
#[derive(Debug, Clone, Copy, PartialEq, Default, bytemuck::Pod, bytemuck::Zeroable)]
#[repr(C)]
pub struct ProbeLateral {
    /// Lateral displacement of the running surface, m.
    pub lat_disp_m: f64,
    /// Its velocity, m/s.
    pub lat_vel_m_s: f64,
    /// Its acceleration, m/s².
    pub lat_acc_m_s2: f64,
    /// Roll of the rail, rad.
    pub roll_rad: f64,
    /// Its rate, rad/s.
    pub roll_rate_rad_s: f64,
    /// Its acceleration, rad/s².
    pub roll_acc_rad_s2: f64,
}

/// The structure under one probe (a bridge deck, a slab or the ground) at the end of the step,
/// in an answer with [`flags::STRUCTURE`] (after the probe records and their lateral values, in
/// the same order); downward positive, zero on the ground.
#[derive(Debug, Clone, Copy, PartialEq, Default, bytemuck::Pod, bytemuck::Zeroable)]
#[repr(C)]
pub struct ProbeStructure {
    /// Displacement of the structure under the probe, m.
    pub disp_m: f64,
    /// Its velocity, m/s.
    pub vel_m_s: f64,
    /// Its acceleration, m/s².
    pub acc_m_s2: f64,
    /// What is under the probe: 0 the ground, 1 a bridge deck, 2 a slab.
    pub kind: u32,
    /// Zero.
    pub reserved: u32,
}

/// States at one probe (rail at `x_m`, the sleeper nearest to it), at the end of the step.
#[derive(Debug, Clone, Copy, PartialEq, Default, bytemuck::Pod, bytemuck::Zeroable)]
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

/// The in-memory header of a [`Request`] or [`Response`] (the wire's [`MessageHeader`]
/// without the counts, which the encoder derives).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Header {
    /// [`PROTOCOL_VERSION`].
    pub version: u32,
    /// Request kind ([`kind`]); a response echoes it.
    pub kind: u32,
    /// Client-chosen sequence number; a response echoes it.
    pub sequence: u64,
    /// Step index (see [`MessageHeader::step_index`]).
    pub step_index: i64,
    /// Time of the state at `step_index`, s.
    pub time_s: f64,
    /// Request: [`flags`]. Response: [`flags::PREPARE_NEXT`] when it carries `next_*`.
    pub flags: u32,
    /// Response: [`status`]. Request: 0.
    pub status: i32,
}

/// One wheel of a [`Request`] in memory: the union of [`HandshakeWheel`] (a handshake's
/// position is `x_end_m`, the state of step 0) and [`StepWheel`].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct WheelInput {
    /// Step: position at the collocation time `t + θΔt`, m.
    pub x_m: f64,
    /// Step: position at the end of the step, m. Handshake: position at step 0, m.
    pub x_end_m: f64,
    /// Step: wheel displacement at the collocation time, m (displacement coupling).
    pub disp_m: f64,
    /// Step: wheel velocity at the collocation time, m/s.
    pub vel_m_s: f64,
    /// Step: contact force at the collocation time, N (force coupling).
    pub force_n: f64,
    /// Step: irregularity of the wheel under the contact, m (displacement coupling).
    pub irregularity_m: f64,
    /// Collocation position of the next step (handshake: of step 0), m (with
    /// [`flags::PREPARE_NEXT`]).
    pub next_x_m: f64,
    /// Handshake: static wheel load, N.
    pub static_load_n: f64,
    /// Handshake: wheel radius, m.
    pub radius_m: f64,
    /// Handshake: the rail the wheel runs on (0 left, 1 right).
    pub rail: u32,
    /// Handshake: zero.
    pub reserved: u32,
    /// Lateral session: the lateral force on the rail, N ([`LateralInput`]).
    pub lateral_force_n: f64,
    /// Lateral session: the contact offset, m ([`LateralInput`]).
    pub contact_offset_m: f64,
}

/// Client → server, in memory ([`super::message::encode_request`] writes the sections its
/// kind uses; [`super::message::decode_request`] reads them back).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Request {
    /// Header.
    pub header: Header,
    /// Handshake: time step, s (must equal the server's `solver.dt_s`).
    pub dt_s: f64,
    /// Handshake: contact-law parameter (see [`contact_model`]; 0 = the scenario's value).
    pub contact_parameter: f64,
    /// Number of wheels used in `wheels` (handshake and step; ≤ [`MAX_WHEELS`]).
    pub n_wheels: u32,
    /// Handshake: [`coupling`] mode.
    pub coupling: u32,
    /// Handshake: [`contact_model`].
    pub contact_model: u32,
    /// How the client waits ([`wait`]); the server notifies only blocking clients.
    pub wait: u32,
    /// Wheels (the first `n_wheels`).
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

/// Server → client, in memory ([`super::message::encode_response`] writes the sections its
/// kind, status and counts use; [`super::message::decode_response`] reads them back and
/// zeroes the session fields of answers that carry none).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Response {
    /// Header (echoes kind and sequence; `status`; the step index and time of the state).
    pub header: Header,
    /// Handshake: accepted time step, s.
    pub dt_s: f64,
    /// Handshake: collocation fraction θ of the server's integrator (1 but for Wilson-θ).
    pub theta: f64,
    /// Handshake: modelled track length, m.
    pub track_length_m: f64,
    /// Handshake: Newmark β of the server's integrator.
    pub beta: f64,
    /// Handshake: Newmark γ.
    pub gamma: f64,
    /// Handshake: generalized-α `α_m` (0 for Wilson-θ, Newmark and HHT-α).
    pub alpha_m: f64,
    /// Handshake: generalized-α `α_f` (HHT-α: −α).
    pub alpha_f: f64,
    /// Handshake: number of track DOFs.
    pub n_dof: u32,
    /// Handshake: the scheme ([`integrator`]).
    pub integrator: u32,
    /// Number of wheels in `wheels` (and rows of the compliance).
    pub n_wheels: u32,
    /// Number of probes in `probes`.
    pub n_probes: u32,
    /// How the server waits ([`wait`]); the client notifies only a blocking server.
    pub wait: u32,
    /// Wheels (the first `n_wheels`).
    pub wheels: [WheelOutput; MAX_WHEELS],
    /// Rail compliance under the wheels at the collocation time, row-major
    /// `n_wheels × n_wheels` in the first entries, m/N: `w = w_free + H Q`.
    pub compliance: [f64; MAX_WHEELS * MAX_WHEELS],
    /// The compliance of the next step (when `header.flags` has [`flags::PREPARE_NEXT`]).
    pub next_compliance: [f64; MAX_WHEELS * MAX_WHEELS],
    /// Lateral session: the wheels' lateral outputs (the first `n_wheels`).
    pub lateral: [LateralOutput; MAX_WHEELS],
    /// Lateral session: `H_QY`, the vertical displacement of contact point `i` per lateral
    /// force of wheel `j` (`e_i ∂φ_i/∂Y_j`), row-major `n × n`, m/N; the lateral displacement
    /// per vertical force is its transpose.
    pub compliance_qy: [f64; MAX_WHEELS * MAX_WHEELS],
    /// Lateral session: `H_YY`, the lateral displacement of surface `i` per lateral force of
    /// wheel `j`, row-major `n × n`, m/N.
    pub compliance_yy: [f64; MAX_WHEELS * MAX_WHEELS],
    /// Lateral session: `compliance_qy` of the next step (with [`flags::PREPARE_NEXT`]).
    pub next_compliance_qy: [f64; MAX_WHEELS * MAX_WHEELS],
    /// Lateral session: `compliance_yy` of the next step (with [`flags::PREPARE_NEXT`]).
    pub next_compliance_yy: [f64; MAX_WHEELS * MAX_WHEELS],
    /// Probes (the first `n_probes`).
    pub probes: [ProbeOutput; MAX_PROBES],
    /// Lateral session: the probes' lateral values (the first `n_probes`).
    pub probe_lateral: [ProbeLateral; MAX_PROBES],
    /// With [`flags::STRUCTURE`]: the structure under each probe (the first `n_probes`).
    pub probe_structure: [ProbeStructure; MAX_PROBES],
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
            beta: 0.0,
            gamma: 0.0,
            alpha_m: 0.0,
            alpha_f: 0.0,
            n_dof: 0,
            integrator: 0,
            n_wheels: 0,
            n_probes: 0,
            wait: wait::BUSY,
            wheels: [WheelOutput::default(); MAX_WHEELS],
            compliance: [0.0; MAX_WHEELS * MAX_WHEELS],
            next_compliance: [0.0; MAX_WHEELS * MAX_WHEELS],
            lateral: [LateralOutput::default(); MAX_WHEELS],
            compliance_qy: [0.0; MAX_WHEELS * MAX_WHEELS],
            compliance_yy: [0.0; MAX_WHEELS * MAX_WHEELS],
            next_compliance_qy: [0.0; MAX_WHEELS * MAX_WHEELS],
            next_compliance_yy: [0.0; MAX_WHEELS * MAX_WHEELS],
            probes: [ProbeOutput::default(); MAX_PROBES],
            probe_lateral: [ProbeLateral::default(); MAX_PROBES],
            probe_structure: [ProbeStructure::default(); MAX_PROBES],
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

    /// Sets the status message (shortened at a character boundary to fit, with "…").
    pub fn set_message(&mut self, text: &str) {
        write_c_str(&mut self.message, text);
    }

    /// Whether the answer carries the next step's values (`next_*`).
    #[must_use]
    pub fn prepared(&self) -> bool {
        self.header.flags & flags::PREPARE_NEXT != 0
    }

    /// Whether the answer carries the lateral sections (a lateral session's answer).
    #[must_use]
    pub fn lateral(&self) -> bool {
        self.header.flags & flags::LATERAL != 0
    }

    /// Whether the answer carries the structure under each probe (a track with a deck or a
    /// slab).
    #[must_use]
    pub fn structure(&self) -> bool {
        self.header.flags & flags::STRUCTURE != 0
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
    /// If it does not fit in [`PATH_LEN`] − 1 bytes or holds a NUL.
    pub fn set_path(&mut self, path: &str) -> Result<(), String> {
        if path.len() >= PATH_LEN {
            return Err(format!(
                "checkpoint path is {} bytes; at most {} fit",
                path.len(),
                PATH_LEN - 1
            ));
        }
        if path.contains('\0') {
            return Err("checkpoint path holds a NUL byte".to_string());
        }
        write_c_str(&mut self.path, path);
        Ok(())
    }
}

pub(crate) fn c_str(bytes: &[u8]) -> &str {
    let end = bytes.iter().position(|&b| b == 0).unwrap_or(bytes.len());
    match std::str::from_utf8(&bytes[..end]) {
        Ok(s) => s,
        Err(e) => std::str::from_utf8(&bytes[..e.valid_up_to()]).unwrap_or(""),
    }
}

fn write_c_str(buf: &mut [u8], text: &str) {
    let cap = buf.len() - 1;
    if text.len() <= cap {
        buf[..text.len()].copy_from_slice(text.as_bytes());
        buf[text.len()] = 0;
        return;
    }
    // Too long: keep the start and mark the cut.
    let ellipsis = "…";
    let mut n = cap - ellipsis.len();
    while !text.is_char_boundary(n) {
        n -= 1;
    }
    buf[..n].copy_from_slice(&text.as_bytes()[..n]);
    buf[n..n + ellipsis.len()].copy_from_slice(ellipsis.as_bytes());
    buf[n + ellipsis.len()] = 0;
}

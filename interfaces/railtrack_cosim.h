/*
 * railtrack co-simulation protocol, version 2 — the C11 mirror of the Rust wire types.
 *
 * The wire types of the iceoryx2 services a `railtrack serve` instance offers. Every struct is
 * plain data with natural C layout (no packing); tests/protocol_layout.rs compiles this header
 * and checks size, alignment and every field offset against the Rust types.
 *
 * Units: SI. Vertical quantities downward positive; contact forces compressive positive.
 * Sequence, coupling modes and the meaning of every field: interfaces/PROTOCOL.md.
 */
#ifndef RAILTRACK_COSIM_H
#define RAILTRACK_COSIM_H

#include <stdint.h>

#define RAILTRACK_PROTOCOL_VERSION 2u
#define RAILTRACK_MAX_WHEELS 64
#define RAILTRACK_MAX_PROBES 16
#define RAILTRACK_MESSAGE_LEN 160
#define RAILTRACK_PATH_LEN 256

/* iceoryx2 type names of the payloads (publish-subscribe, no user header). */
#define RAILTRACK_REQUEST_TYPE_NAME "railtrack_cosim_request_v2"
#define RAILTRACK_RESPONSE_TYPE_NAME "railtrack_cosim_response_v2"

/* Service names, with <instance> the server's --instance and <id> the 32 lowercase hex digits
 * of the client's request publisher id (iceoryx2 UniquePublisherId value, 128 bits; the
 * formats take its high and low 64 bits):
 *   railtrack/<instance>/request              publish-subscribe, client -> server
 *   railtrack/<instance>/request_event        event, wakes a server that blocks
 *   railtrack/<instance>/response/<id>        publish-subscribe, server -> that client only
 *   railtrack/<instance>/response_event/<id>  event, wakes that client when it blocks          */
#define RAILTRACK_SERVICE_FORMAT_REQUEST "railtrack/%s/request"
#define RAILTRACK_SERVICE_FORMAT_RESPONSE "railtrack/%s/response/%016llx%016llx"
#define RAILTRACK_SERVICE_FORMAT_REQUEST_EVENT "railtrack/%s/request_event"
#define RAILTRACK_SERVICE_FORMAT_RESPONSE_EVENT "railtrack/%s/response_event/%016llx%016llx"

/* Over zenoh (`railtrack serve --transport zenoh`): the same structs under the key expressions
 * railtrack/<instance>/request (the attachment: the client id, 16 bytes little endian) and
 * railtrack/<instance>/response/<id> (<id>: the client's zenoh session id, 32 hex digits),
 * packed: "RTZ1", u32 total length, then records {u32 skip, u32 len, len bytes} (little-endian
 * integers; skip zero bytes, copy len bytes). interfaces/PROTOCOL.md, "Over zenoh". */
#define RAILTRACK_ZENOH_PACK_MAGIC "RTZ1"
#define RAILTRACK_ZENOH_KEY_FORMAT_REQUEST "railtrack/%s/request"
#define RAILTRACK_ZENOH_KEY_FORMAT_RESPONSE "railtrack/%s/response/%016llx%016llx"

/* railtrack_header.kind */
#define RAILTRACK_KIND_HANDSHAKE 1u
#define RAILTRACK_KIND_STEP 2u
#define RAILTRACK_KIND_RESET 3u
#define RAILTRACK_KIND_CHECKPOINT 4u
#define RAILTRACK_KIND_RESTORE 5u
#define RAILTRACK_KIND_SHUTDOWN 6u
#define RAILTRACK_KIND_PING 7u
#define RAILTRACK_KIND_RELEASE 8u /* end the session (owner only); the server keeps serving */

/* railtrack_request.coupling */
#define RAILTRACK_COUPLING_DISPLACEMENT 1u
#define RAILTRACK_COUPLING_FORCE 2u

/* railtrack_header.flags (requests) */
#define RAILTRACK_FLAG_TENTATIVE 1u
#define RAILTRACK_FLAG_PREPARE_NEXT 2u

/* railtrack_request.contact_model */
#define RAILTRACK_CONTACT_SCENARIO 0u
#define RAILTRACK_CONTACT_LINEAR 1u
#define RAILTRACK_CONTACT_HERTZ 2u

/* railtrack_request.wait, railtrack_response.wait */
#define RAILTRACK_WAIT_BUSY 0u
#define RAILTRACK_WAIT_SPIN 1u
#define RAILTRACK_WAIT_BLOCK 2u

/* railtrack_header.status (responses) */
#define RAILTRACK_STATUS_OK 0
#define RAILTRACK_STATUS_VERSION_MISMATCH 1
#define RAILTRACK_STATUS_NOT_CONNECTED 2
#define RAILTRACK_STATUS_OUT_OF_SEQUENCE 3
#define RAILTRACK_STATUS_INVALID_VALUE 4
#define RAILTRACK_STATUS_WHEEL_COUNT 5
#define RAILTRACK_STATUS_OFF_TRACK 6
#define RAILTRACK_STATUS_DT_MISMATCH 7
#define RAILTRACK_STATUS_UNKNOWN_KIND 8
#define RAILTRACK_STATUS_CONTACT_FAILED 9
#define RAILTRACK_STATUS_CHECKPOINT_FAILED 10
#define RAILTRACK_STATUS_BUSY 11      /* handshake while another live client owns the session */
#define RAILTRACK_STATUS_NOT_OWNER 12 /* request from a client that does not own the session */

typedef struct railtrack_header {
    uint32_t version;    /* RAILTRACK_PROTOCOL_VERSION */
    uint32_t kind;       /* RAILTRACK_KIND_*; a response echoes it */
    uint64_t sequence;   /* chosen by the client; a response echoes it */
    int64_t step_index;  /* request: step from k to k+1; response: index of the state described */
    double time_s;       /* time of the state at step_index, s (request: step_index * dt) */
    uint32_t flags;      /* request: RAILTRACK_FLAG_*; response: 0 */
    int32_t status;      /* response: RAILTRACK_STATUS_*; request: 0 */
} railtrack_header;

typedef struct railtrack_wheel_input {
    double x_m;            /* position at the collocation time t + theta*dt, m */
    double x_end_m;        /* position at t + dt (rail state reported there), m; handshake: at t = 0 */
    double disp_m;         /* wheel displacement at the collocation time, m (displacement coupling) */
    double vel_m_s;        /* wheel velocity at the collocation time, m/s (informational) */
    double force_n;        /* contact force at the collocation time, N (force coupling) */
    double irregularity_m; /* wheel-side irregularity (flat depth) under the contact, m */
    double next_x_m;       /* collocation position of the next step, m (RAILTRACK_FLAG_PREPARE_NEXT) */
    double static_load_n;  /* handshake: static wheel load for the initial equilibrium, N */
    double radius_m;       /* handshake: wheel radius, m */
    uint32_t rail;         /* handshake: rail of the wheel, 0 left, 1 right (0 on one rail) */
    uint32_t reserved;     /* 0 */
} railtrack_wheel_input;

typedef struct railtrack_request {
    railtrack_header header;
    double dt_s;              /* handshake: time step, s (must equal the server's solver.dt_s) */
    double contact_parameter; /* handshake: k (N/m) or G (m/N^(2/3)); 0 = the scenario's value */
    uint32_t n_wheels;        /* wheels used (1..RAILTRACK_MAX_WHEELS, fixed by the handshake) */
    uint32_t coupling;        /* handshake: RAILTRACK_COUPLING_* */
    uint32_t contact_model;   /* handshake: RAILTRACK_CONTACT_* */
    uint32_t wait;            /* how the client waits: RAILTRACK_WAIT_* */
    railtrack_wheel_input wheels[RAILTRACK_MAX_WHEELS];
    uint8_t path[RAILTRACK_PATH_LEN]; /* checkpoint/restore file, NUL-terminated UTF-8 */
} railtrack_request;

typedef struct railtrack_wheel_output {
    double contact_force_n;    /* contact force at the collocation time, N */
    double penetration_m;      /* penetration at the collocation time, m (displacement coupling) */
    double rail_disp_colloc_m; /* rail under the wheel at the collocation time, w_free + H Q, m */
    double rail_disp_m;        /* rail displacement at x_end_m, t + dt, m */
    double rail_vel_m_s;       /* rail velocity there, m/s */
    double rail_acc_m_s2;      /* rail acceleration there, m/s^2 */
    double w_free_m;           /* contact-free rail displacement at the collocation time, m */
    double next_w_free_m;      /* w_free_m of the next step (RAILTRACK_FLAG_PREPARE_NEXT), m */
    double rail_irregularity_m;      /* the scenario's rail irregularity under the wheel at x_m
                                        (handshake: at x_end_m), m */
    double next_rail_irregularity_m; /* the same at next_x_m (RAILTRACK_FLAG_PREPARE_NEXT), m */
} railtrack_wheel_output;

typedef struct railtrack_probe_output {
    double x_m;              /* probe position, m */
    double rail_disp_m;      /* rail displacement, m */
    double rail_vel_m_s;     /* rail velocity, m/s */
    double rail_acc_m_s2;    /* rail acceleration, m/s^2 */
    double sleeper_disp_m;   /* nearest sleeper displacement, m */
    double sleeper_vel_m_s;  /* nearest sleeper velocity, m/s */
    double sleeper_acc_m_s2; /* nearest sleeper acceleration, m/s^2 */
    uint32_t rail;           /* the probe's rail (sleeper values at that rail's seat) */
    uint32_t reserved;       /* 0 */
} railtrack_probe_output;

typedef struct railtrack_response {
    railtrack_header header;
    double dt_s;           /* accepted time step, s */
    double theta;          /* collocation fraction of the server's integrator (1 for Newmark) */
    double track_length_m; /* modelled track length, m */
    uint32_t n_dof;        /* track degrees of freedom */
    uint32_t n_wheels;     /* entries used in wheels (0 on error) */
    uint32_t n_probes;     /* entries used in probes */
    uint32_t wait;         /* how the server waits: RAILTRACK_WAIT_* */
    railtrack_wheel_output wheels[RAILTRACK_MAX_WHEELS];
    /* rail compliance at the collocation time, row-major n_wheels x n_wheels in the first
       entries, m/N: w = w_free + H Q */
    double compliance[RAILTRACK_MAX_WHEELS * RAILTRACK_MAX_WHEELS];
    double next_compliance[RAILTRACK_MAX_WHEELS * RAILTRACK_MAX_WHEELS];
    railtrack_probe_output probes[RAILTRACK_MAX_PROBES];
    uint8_t message[RAILTRACK_MESSAGE_LEN]; /* status text, NUL-terminated UTF-8 */
} railtrack_response;

#endif /* RAILTRACK_COSIM_H */

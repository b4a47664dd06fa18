/*
 * railtrack co-simulation protocol, version 3 — the C11 mirror of the Rust message records.
 *
 * A message is a slice of 8-byte words (iceoryx2 slice payload, element type name
 * RAILTRACK_WORD_TYPE_NAME, size 8, alignment 8) sized to its content: the 64-byte
 * railtrack_message_header, then the sections its kind, status and counts announce, in this
 * order (each a whole number of words):
 *
 *   HANDSHAKE request          railtrack_handshake_params, n_wheels x railtrack_handshake_wheel
 *                              [flags & LATERAL: n_wheels x railtrack_lateral_input]
 *   STEP request               n_wheels x railtrack_step_wheel
 *                              [flags & LATERAL: n_wheels x railtrack_lateral_input]
 *   CHECKPOINT/RESTORE request the path: text_len bytes of UTF-8, zero-padded to 8
 *   other requests             nothing
 *   response                   [successful HANDSHAKE or PING: railtrack_session_info]
 *                              n_wheels x railtrack_wheel_output
 *                              [flags & LATERAL: n_wheels x railtrack_lateral_output]
 *                              n_matrices x (n_wheels x n_wheels doubles, row-major):
 *                                the compliance, then (flags & PREPARE_NEXT) the next one;
 *                                with LATERAL then H_QY, H_YY, and (PREPARE_NEXT) the next
 *                                step's H_QY, H_YY: n_matrices = (1 + prepared)(1 + 2 lateral)
 *                              n_probes x railtrack_probe_output
 *                              [flags & LATERAL: n_probes x railtrack_probe_lateral]
 *                              [flags & STRUCTURE: n_probes x railtrack_probe_structure]
 *                              the status text: text_len bytes of UTF-8, zero-padded to 8
 *
 * A refusal (status != OK) carries the header and its text only. A reader checks the version
 * first, then that the length is exactly what the counts announce (RAILTRACK_STATUS_MALFORMED
 * otherwise). Every struct is plain data with natural C layout (no packing);
 * tests/protocol_layout.rs compiles this header and checks size, alignment and every field
 * offset against the Rust records.
 *
 * Units: SI. Vertical quantities downward positive; contact forces compressive positive.
 * Sequence, coupling modes and the meaning of every field: interfaces/PROTOCOL.md.
 */
#ifndef RAILTRACK_COSIM_H
#define RAILTRACK_COSIM_H

#include <stdint.h>

#define RAILTRACK_PROTOCOL_VERSION 3u
#define RAILTRACK_MAX_WHEELS 64
#define RAILTRACK_MAX_PROBES 16
#define RAILTRACK_MESSAGE_LEN 1024 /* most bytes of a status text + 1 */
#define RAILTRACK_PATH_LEN 4096    /* most bytes of a checkpoint path + 1 */
#define RAILTRACK_WORD_BYTES 8
#define RAILTRACK_HEADER_BYTES 64
/* Most bytes of a message: the initial_max_slice_len of a publisher, in words, is this / 8. */
#define RAILTRACK_MAX_REQUEST_BYTES 8800
#define RAILTRACK_MAX_RESPONSE_BYTES 210816

/* iceoryx2 type name of the element of every message (publish-subscribe, slice payload). */
#define RAILTRACK_WORD_TYPE_NAME "railtrack_cosim_v3"

/* Service names, with <instance> the server's --instance and <id> the 32 lowercase hex digits
 * of the client's request publisher id (iceoryx2 UniquePublisherId value, 128 bits; the
 * formats take its high and low 64 bits):
 *   railtrack/<instance>/v3/request              publish-subscribe, client -> server
 *   railtrack/<instance>/v3/request_event        event, wakes a server that blocks
 *   railtrack/<instance>/v3/response/<id>        publish-subscribe, server -> that client only
 *   railtrack/<instance>/v3/response_event/<id>  event, wakes that client when it blocks
 * Every service: at most 16 publishers and 4 subscribers, history 0, subscriber buffer 4.  */
#define RAILTRACK_SERVICE_FORMAT_REQUEST "railtrack/%s/v3/request"
#define RAILTRACK_SERVICE_FORMAT_RESPONSE "railtrack/%s/v3/response/%016llx%016llx"
#define RAILTRACK_SERVICE_FORMAT_REQUEST_EVENT "railtrack/%s/v3/request_event"
#define RAILTRACK_SERVICE_FORMAT_RESPONSE_EVENT "railtrack/%s/v3/response_event/%016llx%016llx"
#define RAILTRACK_MAX_CLIENTS 16 /* places of the request service; a server admits at most 15 (--max-clients) */

/* Over zenoh (`railtrack serve --transport zenoh`): the same message bytes under the key
 * expressions railtrack/<instance>/v3/request (the attachment: the client id, 16 bytes little
 * endian) and railtrack/<instance>/v3/response/<id> (<id>: the client's zenoh session id, 32 hex
 * digits). interfaces/PROTOCOL.md, "Over zenoh". */
#define RAILTRACK_ZENOH_KEY_FORMAT_REQUEST "railtrack/%s/v3/request"
#define RAILTRACK_ZENOH_KEY_FORMAT_RESPONSE "railtrack/%s/v3/response/%016llx%016llx"

/* railtrack_message_header.kind */
#define RAILTRACK_KIND_HANDSHAKE 1u
#define RAILTRACK_KIND_STEP 2u
#define RAILTRACK_KIND_RESET 3u
#define RAILTRACK_KIND_CHECKPOINT 4u
#define RAILTRACK_KIND_RESTORE 5u
#define RAILTRACK_KIND_SHUTDOWN 6u
#define RAILTRACK_KIND_PING 7u
#define RAILTRACK_KIND_RELEASE 8u /* end the session (owner only); the server keeps serving */

/* railtrack_handshake_params.coupling */
#define RAILTRACK_COUPLING_DISPLACEMENT 1u
#define RAILTRACK_COUPLING_FORCE 2u

/* railtrack_header.flags (requests) */
#define RAILTRACK_FLAG_TENTATIVE 1u
#define RAILTRACK_FLAG_PREPARE_NEXT 2u
#define RAILTRACK_FLAG_LATERAL 4u /* a lateral session on the 3-D track (PROTOCOL.md, "The 3-D track") */
#define RAILTRACK_FLAG_STRUCTURE 8u /* response: a structure record per probe (a track with a bridge deck or a slab) */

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
#define RAILTRACK_STATUS_MALFORMED 13 /* length does not match the counts; a bad section */

/* railtrack_session_info.integrator */
#define RAILTRACK_INTEGRATOR_WILSON_THETA 1u
#define RAILTRACK_INTEGRATOR_NEWMARK 2u
#define RAILTRACK_INTEGRATOR_HHT 3u
#define RAILTRACK_INTEGRATOR_GENERALIZED_ALPHA 4u    /* Chung-Hulbert */
#define RAILTRACK_INTEGRATOR_GENERALIZED_ALPHA_AB 5u /* Arnold-Bruls: same u, v, forces; accelerations at the step's end */

/* The first 64 bytes of every message. */
typedef struct railtrack_message_header {
    uint32_t version;    /* RAILTRACK_PROTOCOL_VERSION */
    uint32_t kind;       /* RAILTRACK_KIND_*; a response echoes it */
    uint64_t sequence;   /* client-chosen; a response echoes it */
    int64_t step_index;  /* request: steps from step_index to step_index + 1; response: the state's */
    double time_s;       /* time of the state at step_index, s (request: step_index * dt) */
    uint32_t flags;      /* request: RAILTRACK_FLAG_*; response: PREPARE_NEXT when it carries next_* */
    int32_t status;      /* response: RAILTRACK_STATUS_*; request: 0 */
    uint32_t n_wheels;   /* wheel records that follow */
    uint32_t n_probes;   /* response: probe records that follow; request: 0 */
    uint32_t n_matrices; /* response: n_wheels x n_wheels matrices that follow (0, 1, 2); request: 0 */
    uint32_t text_len;   /* bytes of UTF-8 text at the end (path, status text), no NUL */
    uint32_t wait;       /* how the sender waits (RAILTRACK_WAIT_*) */
    uint32_t reserved;   /* 0 */
} railtrack_message_header;

/* After the header of a HANDSHAKE request. */
typedef struct railtrack_handshake_params {
    double dt_s;              /* must equal the server's solver.dt_s */
    double contact_parameter; /* RAILTRACK_CONTACT_*: k (N/m) or G (m/N^(2/3)); 0 = scenario's */
    uint32_t coupling;        /* RAILTRACK_COUPLING_* */
    uint32_t contact_model;   /* RAILTRACK_CONTACT_* */
    uint32_t reserved[2];     /* 0 */
} railtrack_handshake_params;

/* One wheel of a HANDSHAKE request. */
typedef struct railtrack_handshake_wheel {
    double x_m;           /* position at step 0 (static equilibrium), m */
    double next_x_m;      /* collocation position of step 0 (with PREPARE_NEXT), m */
    double static_load_n; /* static wheel load, N */
    double radius_m;      /* wheel radius, m */
    uint32_t rail;        /* 0 left, 1 right (0 on a one-rail track) */
    uint32_t reserved;    /* 0 */
} railtrack_handshake_wheel;

/* One wheel of a STEP request. */
typedef struct railtrack_step_wheel {
    double x_m;            /* position at the collocation time t + theta dt, m */
    double x_end_m;        /* position at t + dt, m (where the rail state is reported) */
    double disp_m;         /* wheel displacement at the collocation time, m (displacement coupling) */
    double vel_m_s;        /* wheel velocity there, m/s */
    double force_n;        /* contact force at the collocation time, N (force coupling) */
    double irregularity_m; /* wheel irregularity under the contact (flat), m (displacement coupling) */
    double next_x_m;       /* collocation position of the next step (with PREPARE_NEXT), m */
} railtrack_step_wheel;

/* One wheel's lateral input of a HANDSHAKE or STEP request of a lateral session. Lateral
 * quantities are positive from rail 0 towards rail 1 on both rails. */
typedef struct railtrack_lateral_input {
    double lateral_force_n;  /* lateral force on the rail's running surface (handshake: static), N */
    double contact_offset_m; /* contact point's offset from the rail's centre line, m (|e| <= 0.05) */
} railtrack_lateral_input;

/* After the header of a successful HANDSHAKE or PING response: the track and its integrator. */
typedef struct railtrack_session_info {
    double dt_s;           /* accepted time step, s */
    double track_length_m; /* modelled track length, m */
    double theta;          /* collocation fraction (Wilson-theta's theta; 1 otherwise) */
    double beta;           /* Newmark beta of the scheme */
    double gamma;          /* Newmark gamma of the scheme */
    double alpha_m;        /* generalized-alpha alpha_m (0 for Wilson-theta, Newmark, HHT) */
    double alpha_f;        /* generalized-alpha alpha_f (HHT-alpha: -alpha; else 0) */
    uint32_t n_dof;        /* number of track DOFs */
    uint32_t integrator;   /* RAILTRACK_INTEGRATOR_* */
} railtrack_session_info;

/* One wheel of a response. */
typedef struct railtrack_wheel_output {
    double contact_force_n;    /* contact force at the collocation time, N */
    double penetration_m;      /* penetration at the collocation time, m (force coupling: the law's for Q) */
    double rail_disp_colloc_m; /* rail displacement under the wheel at the collocation time, m */
    double rail_disp_m;        /* rail displacement under the wheel at t + dt (x_end_m), m */
    double rail_vel_m_s;       /* rail velocity there, m/s */
    double rail_acc_m_s2;      /* rail acceleration there, m/s^2 */
    double w_free_m;           /* contact-free rail displacement at the collocation time, m */
    double next_w_free_m;      /* w_free_m of the next step (with PREPARE_NEXT), m */
    double rail_irregularity_m;      /* rail irregularity under the wheel at x_m, m */
    double next_rail_irregularity_m; /* the same at next_x_m (with PREPARE_NEXT), m */
    double rail_irregularity_end_m;  /* the same at x_end_m (handshake: at x_m), m */
} railtrack_wheel_output;

/* One wheel's lateral output of an answer of a lateral session: the running surface's lateral
 * displacement v + h phi and the rail's roll phi (positive turning the head towards rail 1). */
typedef struct railtrack_lateral_output {
    double rail_lat_disp_colloc_m; /* lateral displacement at the collocation time, m */
    double lat_free_m;             /* the same without any wheel force, m */
    double lat_vel_free_m_s;       /* its velocity without any wheel force, m/s (with forces:
                                      + gamma/(beta theta dt) (rail_lat_disp_colloc_m - lat_free_m)) */
    double rail_roll_colloc_rad;   /* roll at the collocation time, rad */
    double rail_lat_disp_m;        /* lateral displacement at t + dt (x_end_m), m */
    double rail_lat_vel_m_s;       /* its velocity, m/s */
    double rail_roll_rad;          /* roll at t + dt, rad */
    double rail_roll_rate_rad_s;   /* its rate, rad/s */
    double next_lat_free_m;        /* lat_free_m of the next step (with PREPARE_NEXT), m */
    double next_lat_vel_free_m_s;  /* lat_vel_free_m_s of the next step (with PREPARE_NEXT), m/s */
} railtrack_lateral_output;

/* One probe's lateral motion in an answer of a lateral session, at the end of the step. */
typedef struct railtrack_probe_lateral {
    double lat_disp_m;      /* running surface's lateral displacement, m */
    double lat_vel_m_s;     /* m/s */
    double lat_acc_m_s2;    /* m/s^2 */
    double roll_rad;        /* rail roll, rad */
    double roll_rate_rad_s; /* rad/s */
    double roll_acc_rad_s2; /* rad/s^2 */
} railtrack_probe_lateral;

/* The structure under one probe at the end of the step, in an answer with FLAG_STRUCTURE (a
 * track with a bridge deck or a slab); downward positive, zero on the ground. */
typedef struct railtrack_probe_structure {
    double disp_m;     /* displacement of the deck or slab under the probe, m */
    double vel_m_s;    /* m/s */
    double acc_m_s2;   /* m/s^2 */
    uint32_t kind;     /* 0 the ground, 1 a bridge deck, 2 a slab */
    uint32_t reserved; /* zero */
} railtrack_probe_structure;

/* One probe of a response: rail at x_m, the sleeper nearest to it, at the end of the step. */
typedef struct railtrack_probe_output {
    double x_m;
    double rail_disp_m;
    double rail_vel_m_s;
    double rail_acc_m_s2;
    double sleeper_disp_m;
    double sleeper_vel_m_s;
    double sleeper_acc_m_s2;
    uint32_t rail;     /* the probe's rail (0 or 1) */
    uint32_t reserved; /* 0 */
} railtrack_probe_output;

#endif /* RAILTRACK_COSIM_H */

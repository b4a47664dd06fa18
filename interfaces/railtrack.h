/*
 * railtrack.h — the C ABI of librailtrack (cdylib `librailtrack.so`, staticlib `librailtrack.a`).
 *
 * One opaque handle over either
 *   - an EMBEDDED track, solved in the caller's process (railtrack_open_embedded), or
 *   - a CLIENT of a running `railtrack serve --instance NAME` over iceoryx2 shared memory
 *     (railtrack_open_client),
 * with the same calls and semantics, so a host switches between them with the line that opens
 * the handle. No knowledge of iceoryx2 or of the message layout is needed.
 *
 * Conventions: SI units, vertical quantities downward positive, contact forces compressive
 * positive. Wheel arrays have the n_wheels of the handshake; matrices are n × n row-major.
 * Time points: a step from t = kΔt evaluates the contact at the collocation time t + θΔt
 * (θ from railtrack_info; 1 for Newmark and HHT-α; the scheme from railtrack_integrator);
 * positions x_m are at the collocation time,
 * x_end_m at t + Δt, where the rail state is reported.
 *
 * Errors: every function returns RAILTRACK_OK (0) or a negative code; the text of the last
 * error of the calling thread (naming the field and the allowed range) is copied out by
 * railtrack_last_error. A refused call changes nothing. No panic crosses the boundary.
 * Threads: a handle is used by one thread at a time; handles are independent.
 * Pointers: inputs must point to as many readable values as stated; outputs may be NULL
 * (not written) unless stated otherwise.
 */
#ifndef RAILTRACK_H
#define RAILTRACK_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

#define RAILTRACK_ABI_VERSION 7

#define RAILTRACK_OK 0
#define RAILTRACK_ERR_ARGUMENT (-1)
#define RAILTRACK_ERR_SCENARIO (-2)
#define RAILTRACK_ERR_REFUSED (-3)
#define RAILTRACK_ERR_TRANSPORT (-4)
#define RAILTRACK_ERR_INTERNAL (-5) /* caught at the boundary: the handle is poisoned, only
                                       railtrack_close is left */
#define RAILTRACK_ERR_BUFFER (-6)
#define RAILTRACK_ERR_UNSUPPORTED (-7)

/* coupling modes of railtrack_handshake */
#define RAILTRACK_COUPLING_DISPLACEMENT 1u /* the track solves the contact from wheel displacements */
#define RAILTRACK_COUPLING_FORCE 2u        /* the caller sends the contact forces */

/* flags of railtrack_step */
#define RAILTRACK_TENTATIVE 1u    /* compute the step, do not commit it */
#define RAILTRACK_PREPARE_NEXT 2u /* also return w_free and the compliance of the next step */

/* columns of one probe row of railtrack_step_outputs.probes */
#define RAILTRACK_PROBE_COLUMNS 8
/* columns of one probe row of railtrack_lateral_outputs.probes (ABI 5) */
#define RAILTRACK_LATERAL_PROBE_COLUMNS 6
/* columns of one row of railtrack_get_structure (ABI 6): kind (0 the ground, 1 a bridge deck,
 * 2 a slab), disp_m, vel_m_s, acc_m_s2 of the structure under the probe (downward positive) */
#define RAILTRACK_STRUCTURE_PROBE_COLUMNS 4

/* schemes of railtrack_integrator_info.kind */
#define RAILTRACK_WILSON_THETA 1u
#define RAILTRACK_NEWMARK 2u
#define RAILTRACK_HHT 3u
#define RAILTRACK_GENERALIZED_ALPHA 4u     /* Chung–Hulbert */
#define RAILTRACK_GENERALIZED_ALPHA_AB 5u  /* Arnold–Brüls: same u, v, forces; accelerations at the step's end */

typedef struct railtrack_t railtrack_t;

/* The track's integrator: the scheme a client steps its own bodies with for an exact coupling.
 * Newmark: u₁ = u₀ + Δt v₀ + Δt² ((½ − β) a₀ + β a₁), v₁ = v₀ + Δt ((1 − γ) a₀ + γ a₁).
 * HHT-α enforces M a₁ + (1 + α)(C v₁ + K u₁) − α (C v₀ + K u₀) = (1 + α) F₁ − α F₀.
 * Generalized-α (Chung–Hulbert) enforces
 *   M [(1 − α_m) a₁ + α_m a₀] + (1 − α_f)(C v₁ + K u₁) + α_f (C v₀ + K u₀) = (1 − α_f) F₁ + α_f F₀
 * (HHT-α is α_m = 0, α_f = −α).
 * Wilson-θ: linear acceleration (β = 1/6, γ = 1/2) over θΔt, equilibrium at t + θΔt. */
typedef struct railtrack_integrator_info {
    uint32_t kind;     /* RAILTRACK_WILSON_THETA, _NEWMARK, _HHT, _GENERALIZED_ALPHA or _GENERALIZED_ALPHA_AB */
    uint32_t reserved; /* 0 */
    double theta;      /* collocation fraction θ (1 but for Wilson-θ) */
    double beta;       /* Newmark β */
    double gamma;      /* Newmark γ */
    double alpha;      /* HHT α in [-1/3, 0] (0 for the other schemes) */
    double alpha_m;    /* generalized-α α_m (0 for the other schemes) */
    double alpha_f;    /* generalized-α α_f (HHT-α: -α; 0 for Wilson-θ and Newmark) */
} railtrack_integrator_info;

/* Outputs of a start or a step; every pointer may be NULL (not written). Wheel arrays [n] are
 * at the collocation time unless stated; the rail state under each wheel is at t + Δt, at
 * x_end_m. */
typedef struct railtrack_step_outputs {
    double *contact_force_n;  /* [n] at the collocation time, N */
    double *rail_disp_m;      /* [n] rail under each wheel at t + Δt (x_end_m), m */
    double *w_free_m;         /* [n] rail at the collocation time without contact forces, m */
    double *compliance;       /* [n*n] rail compliance of this step: w = w_free + H Q, m/N */
    double *next_w_free_m;    /* [n] with RAILTRACK_PREPARE_NEXT: next step's w_free, m */
    double *next_compliance;  /* [n*n] with RAILTRACK_PREPARE_NEXT: next step's H, m/N */
    /* ABI 2 */
    double *penetration_m;            /* [n] penetration δ (force coupling: the law's for Q), m */
    double *rail_disp_colloc_m;       /* [n] rail under each wheel, w_free + H Q, m */
    double *rail_vel_m_s;             /* [n] rail velocity under each wheel at t + Δt, m/s */
    double *rail_acc_m_s2;            /* [n] rail acceleration there, m/s² */
    double *rail_irregularity_m;      /* [n] the rail's irregularity on the wheel's rail, m */
    double *next_rail_irregularity_m; /* [n] with RAILTRACK_PREPARE_NEXT: the same at next_x_m */
    double *probes;           /* [probe_capacity * RAILTRACK_PROBE_COLUMNS], one row per probe:
                                 x_m, rail_disp_m, rail_vel_m_s, rail_acc_m_s2,
                                 sleeper_disp_m, sleeper_vel_m_s, sleeper_acc_m_s2, rail
                                 (every probe on rail 0, then on rail 1), at t + Δt */
    uint32_t probe_capacity;  /* rows `probes` has room for */
    uint32_t *n_probes;       /* receives the number of probe rows of the answer */
    /* ABI 4 */
    double *rail_irregularity_end_m;  /* [n] the rail's irregularity at x_end_m (Wilson-θ: where
                                         the reported force's law applies), m */
} railtrack_step_outputs;

/* ABI 5: the lateral answers of the last start or step on the 3-D track (track.model = "3d");
 * every pointer may be NULL (not written). Lateral displacements are those of the running
 * surface v + h phi, positive from rail 0 towards rail 1 on both rails; roll positive when it
 * moves the head towards rail 1 (interfaces/PROTOCOL.md, "The 3-D track"). */
typedef struct railtrack_lateral_outputs {
    double *rail_lat_disp_m;        /* [n] under each wheel at t + Δt (x_end_m), m */
    double *rail_lat_vel_m_s;       /* [n] its velocity, m/s */
    double *rail_roll_rad;          /* [n] roll under each wheel at t + Δt, rad */
    double *rail_roll_rate_rad_s;   /* [n] its rate, rad/s */
    double *rail_lat_disp_colloc_m; /* [n] lateral displacement at the collocation time, m */
    double *rail_roll_colloc_rad;   /* [n] roll at the collocation time, rad */
    double *lat_free_m;             /* [n] lateral displacement without any wheel force, m */
    double *lat_vel_free_m_s;       /* [n] its velocity, m/s (with forces:
                                       + γ/(β θ Δt) (rail_lat_disp_colloc_m − lat_free_m)) */
    double *compliance_qy;          /* [n*n] H_QY: contact point i's vertical displacement per
                                       lateral force of wheel j, m/N (H_YQ is its transpose) */
    double *compliance_yy;          /* [n*n] H_YY: surface i's lateral displacement per lateral
                                       force of wheel j, m/N */
    double *next_lat_free_m;        /* [n] with RAILTRACK_PREPARE_NEXT: the next step's, m */
    double *next_lat_vel_free_m_s;  /* [n] with RAILTRACK_PREPARE_NEXT: the next step's, m/s */
    double *next_compliance_qy;     /* [n*n] with RAILTRACK_PREPARE_NEXT: the next step's */
    double *next_compliance_yy;     /* [n*n] with RAILTRACK_PREPARE_NEXT: the next step's */
    double *probes;                 /* [probe_capacity * RAILTRACK_LATERAL_PROBE_COLUMNS]:
                                       lat_disp_m, lat_vel_m_s, lat_acc_m_s2, roll_rad,
                                       roll_rate_rad_s, roll_acc_rad_s2 per probe row of
                                       railtrack_step_outputs.probes, at t + Δt */
    uint32_t probe_capacity;        /* rows `probes` has room for */
    uint32_t *n_probes;             /* receives the number of probe rows */
} railtrack_lateral_outputs;

uint32_t railtrack_abi_version(void);
/* The library version, a static NUL-terminated string. */
const char *railtrack_version(void);
/* Copies the calling thread's last error (NUL-terminated, truncated to len) and returns its full
 * length in bytes. */
size_t railtrack_last_error(char *buf, size_t len);

/* scenario_toml: TOML text layered over the embedded default scenario (NULL: the default). */
int railtrack_open_embedded(const char *scenario_toml, railtrack_t **out_handle);
/* Client of `railtrack serve --instance instance`, waiting with the adaptive hybrid (spin, then
 * block; railtrack_open_client_wait chooses); timeout_s for the server to appear and for every
 * answer, in (0, 3600]. */
int railtrack_open_client(const char *instance, double timeout_s, railtrack_t **out_handle);
/* As railtrack_open_client over transport "iceoryx2" or "zenoh" (`railtrack serve --transport
 * zenoh` on this or another host; needs a library built with the `zenoh` feature, else
 * RAILTRACK_ERR_ARGUMENT). zenoh_config: a zenoh configuration file (JSON5), NULL for zenoh's
 * defaults; must be NULL with iceoryx2. */
int railtrack_open_client_transport(const char *instance, const char *transport,
                                    const char *zenoh_config, double timeout_s,
                                    railtrack_t **out_handle);
/* As railtrack_open_client_transport, waiting for answers as `wait` says: 0 busy polling
 * (lowest latency, one core busy), 1 spin then block, 2 block. */
int railtrack_open_client_wait(const char *instance, const char *transport,
                               const char *zenoh_config, uint32_t wait, double timeout_s,
                               railtrack_t **out_handle);

/* Closes the handle (NULL is ignored); a client ends its session, it does not stop the
 * server. */
void railtrack_close(railtrack_t *h);

/* Δt (s), θ and the modelled track length (m); NaN for a client before its handshake. */
int railtrack_info(railtrack_t *h, double *dt_s, double *theta, double *track_length_m);

/* The track's integrator: its scheme and coefficients (client handles: the server's, from the
 * answer to their last handshake; before it RAILTRACK_ERR_REFUSED). */
int railtrack_integrator(railtrack_t *h, railtrack_integrator_info *info);

/* Rails of the first n wheels for the next handshake (rails[j]: 0 left, 1 right; the others
 * and every wheel of a one-rail track: 0). */
int railtrack_set_rails(railtrack_t *h, uint32_t n, const uint8_t *rails);

/* Starts a session: n_wheels (1..64) at x_m[n] in static equilibrium under static_load_n[n];
 * dt_s must equal the track's. next_x_m[n] (may be NULL) prepares step 0 at those collocation
 * positions. outputs (may be NULL): the static loads as contact forces, the rail under each
 * wheel, the rail irregularities, the probes, and with next_x_m the next_* of step 0. */
int railtrack_start(railtrack_t *h, uint32_t n_wheels, uint32_t coupling, double dt_s,
                    const double *x_m, const double *static_load_n, double wheel_radius_m,
                    const double *next_x_m, const railtrack_step_outputs *outputs);

/* railtrack_start without preparing step 0; rail_disp_m[n] (may be NULL): the rail under each
 * wheel. */
int railtrack_handshake(railtrack_t *h, uint32_t n_wheels, uint32_t coupling, double dt_s,
                        const double *x_m, const double *static_load_n, double wheel_radius_m,
                        double *rail_disp_m);

/* One step from t = kΔt (k counts committed steps since the handshake).
 * x_m[n]: collocation positions; x_end_m[n]: positions at t + Δt;
 * input[n]: wheel displacements at the collocation time (displacement coupling, m) or contact
 *           forces (force coupling, N);
 * irregularity_m[n]: displacement coupling only, may be NULL (0); must be NULL in force
 *                   coupling;
 * next_x_m[n]: with RAILTRACK_PREPARE_NEXT, the next step's collocation positions, else NULL. */
int railtrack_step(railtrack_t *h, uint32_t flags, const double *x_m, const double *x_end_m,
                   const double *input, const double *irregularity_m, const double *next_x_m,
                   const railtrack_step_outputs *outputs);

/* ABI 5, the 3-D track: the lateral forces lateral_force_n[n] (N, on the running surface,
 * towards rail 1) and contact offsets contact_offset_m[n] (m, from the rail's centre line,
 * towards rail 1, |e| <= 0.05) of the first n wheels, for the next start and every following
 * step (the other wheels 0; n = 0 clears them). The contact law then acts on the contact
 * point's vertical displacement w + e phi (rail_disp_*, w_free_m and the compliance are the
 * contact point's). A vertical track refuses non-zero values at the start or step; a client
 * handle opens a lateral session at its next start when they are set (on a running session that
 * is not lateral: RAILTRACK_ERR_REFUSED). */
int railtrack_set_lateral(railtrack_t *h, uint32_t n, const double *lateral_force_n,
                          const double *contact_offset_m);
/* ABI 5: the lateral answers of the last start or step into outputs (a vertical track or a
 * session that is not lateral: RAILTRACK_ERR_UNSUPPORTED). */
int railtrack_get_lateral(railtrack_t *h, const railtrack_lateral_outputs *outputs);
/* ABI 6, bridges and slab track: the structure under every probe of the last start or step,
 * in the order of the probe rows, into rows[capacity * RAILTRACK_STRUCTURE_PROBE_COLUMNS] (may
 * be NULL); *n_rows (may be NULL) receives the number of probes. A track without a bridge deck
 * or a slab (or without probes): RAILTRACK_ERR_UNSUPPORTED. */
int railtrack_get_structure(railtrack_t *h, double *rows, uint32_t capacity, uint32_t *n_rows);

/* ABI 7: puts the calling thread (a client's stepping thread) into the real-time mode of
 * `railtrack vehicle --realtime`: memory locked (mlockall), stack prefaulted, pinned to cpu (-1:
 * the first core this process may use) and under SCHED_FIFO at priority (1-99). *granted (may be
 * NULL) receives the RAILTRACK_REALTIME_* bits of what holds; what the host refused is in
 * railtrack_last_error (empty when all holds). A core outside the process's set or a priority
 * outside 1-99: RAILTRACK_ERR_ARGUMENT, nothing done. Results never depend on it. */
#define RAILTRACK_REALTIME_LOCKED 1u
#define RAILTRACK_REALTIME_PINNED 2u
#define RAILTRACK_REALTIME_FIFO 4u
int railtrack_realtime(int32_t cpu, int32_t priority, uint32_t *granted);

/* Embedded handles: the complete state into buf[cap]; *len receives its size (with a NULL or
 * too small buf: RAILTRACK_ERR_BUFFER and the size needed). Client handles:
 * RAILTRACK_ERR_UNSUPPORTED. */
int railtrack_checkpoint(railtrack_t *h, uint8_t *buf, size_t cap, size_t *len);
/* Embedded handles: back to the state of buf[len], a checkpoint of this track. Bytes that are
 * not one (too short, truncated, damaged: a checksum mismatch, another format or track) give
 * RAILTRACK_ERR_REFUSED with the reason in railtrack_last_error, and nothing changes; a NULL
 * buf gives RAILTRACK_ERR_ARGUMENT. */
int railtrack_restore(railtrack_t *h, const uint8_t *buf, size_t len);

int railtrack_reset(railtrack_t *h);    /* back to the state of the handshake */
int railtrack_ping(railtrack_t *h);     /* a round trip without effect */
int railtrack_release(railtrack_t *h);  /* end the session: a client's server serves others */
int railtrack_shutdown(railtrack_t *h); /* client: ask the server to stop; embedded: no effect */

#ifdef __cplusplus
}
#endif

#endif /* RAILTRACK_H */

/* ${name}.h -- the ${method} controller as a sampled-data, allocation-free C library.
 *
${about}
 *
${usage}
 */
#ifndef ${macro}_H
#define ${macro}_H

#include "${step_fn}.h" /* casadi_real (double), casadi_int, ${step_fn}_SZ_* */

#ifdef __cplusplus
extern "C" {
#endif

#define ${macro}_SAMPLE_TIME ${sample_time} /* sampling period T [s] */
#define ${macro}_SAMPLE_RATE ${rate_hz} /* 1 / T [Hz] */
#define ${macro}_N_JOINTS ${n} /* active joints */
#define ${macro}_N_STATE ${n_state} /* controller states (doubles in ${name}_state) */
#define ${macro}_TRAJECTORY_EMBEDDED ${embedded} /* 1: q_d(t) computed inside */
/* work arrays of the generated code (sizes from its header), kept in the state */
#define ${macro}_SZ_ARG ${step_fn}_SZ_ARG
#define ${macro}_SZ_RES ${step_fn}_SZ_RES
#define ${macro}_SZ_IW (${step_fn}_SZ_IW > 0 ? ${step_fn}_SZ_IW : 1)
#define ${macro}_SZ_W (${step_fn}_SZ_W > 0 ? ${step_fn}_SZ_W : 1)

/* What ${name}_step reads: the sample at t_k. */
typedef struct {
${input_fields}
} ${name}_input;

/* What ${name}_step writes: the torque to hold on [t_k, t_k + T) and diagnostics. */
typedef struct {
${output_fields}
} ${name}_output;

/* The controller's memory: its states (advanced by ${name}_step) and work arrays. */
typedef struct {
${state_fields}
    casadi_int iw[${macro}_SZ_IW]; /* integer work of ${step_fn} */
    casadi_real w[${macro}_SZ_W]; /* real work of ${step_fn} */
} ${name}_state;

/* Set the states to the design's initial values (before the first sample). */
void ${name}_initialize(${name}_state* state);

/* What ${name}_step returns. */
typedef enum {
    ${macro}_OK = 0,               /* output holds the torque to apply; the state advanced */
    ${macro}_NONFINITE_INPUT = 1,  /* an input is NaN or infinite: nothing written, state kept */
    ${macro}_STEP_FAILED = 2,      /* the generated ${step_fn} returned an error: state kept */
    ${macro}_DIVERGED = 3          /* the torque or the next state is not finite: state kept;
                                    * stop the arm (the design's guarantee no longer holds) */
} ${name}_status;

/* One sample: output <- tau(t_k, x_k, q_k, qdot_k), state x_k <- x_{k+1}.
 * Returns a ${name}_status (${macro}_OK = 0); on any other value output.tau must not be
 * applied (it may be partly written) and the state is as before the call. */
int ${name}_step(${name}_state* state, const ${name}_input* input, ${name}_output* output);

/* End of use: clears the state (there is nothing to release). */
void ${name}_terminate(${name}_state* state);

#ifdef __cplusplus
} /* extern "C" */
#endif

#endif /* ${macro}_H */

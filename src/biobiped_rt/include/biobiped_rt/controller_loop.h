/* The controller's per-period path in C (biobiped_rt): wait for the joint and motor states, take
 * them, call the compiled law, publish the motor commands.
 *
 * The Python node (biobiped_control.controller_node, controller.loop: compiled) fills a
 * bb_controller_loop with its rcl handles (rclpy's node, context, command publisher and clock) and
 * calls bb_controller_loop_init when it is configured: the loop's subscriptions (the states and, on
 * sim time, /clock) exist from then on, as the Python path's do, so that they are matched with
 * their publishers before the node is activated. At each activation it sets the law's C entry
 * point (biobiped_control.kernel.command_c: the law is written once, in the model package's numba
 * code) and the plan's buffers, then calls bb_controller_loop_run from a thread of its own; ctypes
 * releases the GIL for the call. Python keeps what is not per period: the lifecycle, parameters,
 * the trajectory, diagnostics and the fault's text (it reads the counters below).
 * bb_controller_loop_run returns when `stop` is set (within period_ns), 0 on success, else -1 with
 * `error` saying why; bb_controller_loop_fini (at cleanup) takes the subscriptions down. The layout
 * is mirrored by biobiped_control.compiled_loop.Loop (ctypes).
 */
#ifndef BIOBIPED_RT__CONTROLLER_LOOP_H_
#define BIOBIPED_RT__CONTROLLER_LOOP_H_

#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

#define BB_MOTORS 6
#define BB_NAME 64
#define BB_TEXT 256
#define BB_STALE 100   /* fault: no complete state for stale_ns (the law's own statuses are below 100) */

typedef int32_t (*bb_law_fn)(const double *time, int64_t n, const double *position, const double *velocity,
                             const double *torque, double t, const double *state, const double *params,
                             int64_t m, double *out);

typedef struct bb_controller_loop {
  /* in: set before bb_controller_loop_run */
  void *node;                 /* rcl_node_t * */
  void *context;              /* rcl_context_t * */
  void *publisher;            /* rcl_publisher_t * of /biobiped/motor_commands */
  void *clock;                /* rcl_clock_t * of the node (ROS time: staleness) */
  bb_law_fn law;
  const double *time;         /* the plan: samples (n), position, velocity, torque (n x 6) */
  const double *position;
  const double *velocity;
  const double *torque;
  int64_t samples;
  const double *params;       /* biobiped_control.kernel's params layout */
  char joint_names[BB_MOTORS][BB_NAME];
  char motor_names[BB_MOTORS][BB_NAME];
  int64_t stale_ns;           /* no complete state for this long on the node's clock: safe command */
  int64_t period_ns;          /* the longest wait: staleness and stop are checked at least this often */
  int32_t state_depth;        /* of the state subscriptions (reliable, volatile, keep last) */
  int32_t use_sim_time;       /* take /clock too and set the node clock's ROS time override from it */
  int32_t clock_depth;
  void *impl;                 /* the subscriptions, wait set and messages: bb_controller_loop_init/_fini */
  volatile int32_t stop;      /* set by the caller: the loop returns */
  /* out: written by the loop, read by the node */
  volatile int32_t fault;     /* 0: none; the law's status, or BB_STALE, of the last safe command */
  volatile int64_t commands;
  volatile int64_t safe_commands;
  volatile int64_t overruns;  /* periods whose compute took longer than period_ns */
  volatile int64_t malformed; /* state messages refused (a name missing) */
  volatile int64_t t_start;   /* stamp the trajectory started at [ns]; -1 before */
  volatile int64_t last_commanded;  /* stamp of the last state commanded [ns]; -1 before */
  double fault_state[4 * BB_MOTORS];  /* q, q_dot, theta, theta_dot of the state a fault was found in */
  /* statistics since the reader last zeroed them */
  double compute_ns_sum;
  double compute_ns_max;
  int64_t compute_count;
  double step_ns_sum;         /* stamp steps between commanded states */
  double step_ns_max;
  int64_t step_count;
  char error[BB_TEXT];
} bb_controller_loop;

/* 0, or -1 with `error` saying why (nothing is left allocated then) */
int32_t bb_controller_loop_init(bb_controller_loop *loop);
/* At activation, before run: the states that came while inactive are dropped (the Python path's
 * pairing starts afresh at each activation too); the newest /clock message is the node's time. */
void bb_controller_loop_drain(bb_controller_loop *loop);
int32_t bb_controller_loop_run(bb_controller_loop *loop);
void bb_controller_loop_fini(bb_controller_loop *loop);
/* sizeof(bb_controller_loop), for the ctypes mirror's check */
int64_t bb_controller_loop_size(void);
/* what the loop takes of the law's layout, for biobiped_control.compiled_loop's check against
 * biobiped_control.kernel: BB_MOTORS, ROWS, the rows OUT_MODE, OUT_VOLTAGE, OUT_POSITION,
 * OUT_VELOCITY, OUT_KP, OUT_KD, OUT_FEEDFORWARD, then BB_STALE */
#define BB_LAYOUT 10
void bb_controller_loop_layout(int64_t out[BB_LAYOUT]);

#ifdef __cplusplus
}
#endif

#endif  /* BIOBIPED_RT__CONTROLLER_LOOP_H_ */

/* The controller's per-period path in C: see include/biobiped_rt/controller_loop.h.
 *
 * What it does per message, as biobiped_control.controller_node does in Python
 * (biobiped_control.core.StatePairing): a joint state and a motor state of the same stamp make one
 * complete state, commanded once — or once more when the source sends the same stamp again (the
 * lockstep sim republishes a state whose command it did not get). The command is the compiled law's
 * (loop->law), stamped with the state's stamp; a state the law refuses (non-finite, a joint beyond
 * its limits) gets the safe command (every drive at 0 V), as does a wait with no complete state for
 * stale_ns on the node's clock.
 */
#include "biobiped_rt/controller_loop.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include <rcl/error_handling.h>
#include <rcl/rcl.h>
#include <rcl/time.h>
#include <rcl/wait.h>
#include <rcutils/logging_macros.h>
#include <rosidl_runtime_c/primitives_sequence_functions.h>
#include <rosidl_runtime_c/string_functions.h>

#include <biobiped_msgs/msg/motor_commands.h>
#include <biobiped_msgs/msg/motor_states.h>
#include <rosgraph_msgs/msg/clock.h>
#include <sensor_msgs/msg/joint_state.h>

#define M BB_MOTORS
/* a call whose failure leaves nothing to do (clearing, finalizing): its error is reset */
#define IGNORE(call) do { rcl_ret_t ignored_ = (call); (void)ignored_; } while (0)
/* the law's out rows: biobiped_control.kernel's OUT_* and ROWS (checked at load: bb_controller_loop_layout) */
enum { OUT_MODE, OUT_VOLTAGE, OUT_POSITION, OUT_VELOCITY, OUT_KP, OUT_KD, OUT_FEEDFORWARD, ROWS };

typedef struct {
  int64_t ns;             /* -1: none yet */
  double position[M];
  double velocity[M];
} sample_t;

static int64_t steady_ns(void)
{
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return (int64_t)ts.tv_sec * 1000000000LL + ts.tv_nsec;
}

static int64_t node_now(bb_controller_loop *loop)
{
  rcl_time_point_value_t now = 0;
  if (rcl_clock_get_now((rcl_clock_t *)loop->clock, &now) != RCL_RET_OK) {
    rcl_reset_error();
    return steady_ns();
  }
  return now;
}

static int fail(bb_controller_loop *loop, const char *what)
{
  snprintf(loop->error, BB_TEXT, "%s: %s", what, rcl_get_error_string().str);
  rcl_reset_error();
  return -1;
}

/* The message's values in our name order; 0, or -1 when a name we drive is missing. An array whose
 * length differs from the names' reads as NaN, as biobiped_ros.messages.StateDecoder reads it (the
 * law's guard then answers that state with the safe command). */
static int reorder(const rosidl_runtime_c__String__Sequence *names, const rosidl_runtime_c__double__Sequence *position,
                   const rosidl_runtime_c__double__Sequence *velocity, char expected[M][BB_NAME], sample_t *out)
{
  int position_ok = position->size == names->size, velocity_ok = velocity->size == names->size;
  for (int j = 0; j < M; ++j) {
    size_t k = (j < (int)names->size && strcmp(names->data[j].data, expected[j]) == 0) ? (size_t)j : names->size;
    if (k == names->size) {
      for (k = 0; k < names->size; ++k) {
        if (strcmp(names->data[k].data, expected[j]) == 0) {
          break;
        }
      }
      if (k == names->size) {
        return -1;
      }
    }
    out->position[j] = position_ok ? position->data[k] : NAN;
    out->velocity[j] = velocity_ok ? velocity->data[k] : NAN;
  }
  return 0;
}

/* A taken state message as a sample in our name order: 0, or -1 (counted, logged at most once a
 * second) when it lacks a name this controller drives. */
static int sample_of(bb_controller_loop *loop, const char *logger, const char *topic,
                     const builtin_interfaces__msg__Time *stamp, const rosidl_runtime_c__String__Sequence *names,
                     const rosidl_runtime_c__double__Sequence *position,
                     const rosidl_runtime_c__double__Sequence *velocity, char expected[M][BB_NAME], sample_t *out)
{
  out->ns = (int64_t)stamp->sec * 1000000000LL + stamp->nanosec;
  if (reorder(names, position, velocity, expected, out) != 0) {
    loop->malformed += 1;
    RCUTILS_LOG_ERROR_THROTTLE_NAMED(RCUTILS_STEADY_TIME, 1000, logger,
                                     "%s: message lacks a name this controller drives",
                                     topic);
    return -1;
  }
  return 0;
}

static int init_command(biobiped_msgs__msg__MotorCommands *cmd, char names[M][BB_NAME])
{
  if (!biobiped_msgs__msg__MotorCommands__init(cmd) || !rosidl_runtime_c__String__Sequence__init(&cmd->name, M) ||
      !rosidl_runtime_c__uint8__Sequence__init(&cmd->mode, M) ||
      !rosidl_runtime_c__double__Sequence__init(&cmd->voltage, M) ||
      !rosidl_runtime_c__double__Sequence__init(&cmd->position, M) ||
      !rosidl_runtime_c__double__Sequence__init(&cmd->velocity, M) ||
      !rosidl_runtime_c__double__Sequence__init(&cmd->kp, M) || !rosidl_runtime_c__double__Sequence__init(&cmd->kd, M) ||
      !rosidl_runtime_c__double__Sequence__init(&cmd->feedforward_voltage, M)) {
    return -1;
  }
  for (int j = 0; j < M; ++j) {
    if (!rosidl_runtime_c__String__assign(&cmd->name.data[j], names[j])) {
      return -1;
    }
  }
  return 0;
}

static int publish(bb_controller_loop *loop, biobiped_msgs__msg__MotorCommands *cmd, const double out[ROWS][M],
                   int64_t ns)
{
  cmd->header.stamp.sec = (int32_t)(ns / 1000000000LL);
  cmd->header.stamp.nanosec = (uint32_t)(ns % 1000000000LL);
  for (int j = 0; j < M; ++j) {
    cmd->mode.data[j] = (uint8_t)out[OUT_MODE][j];
    cmd->voltage.data[j] = out[OUT_VOLTAGE][j];
    cmd->position.data[j] = out[OUT_POSITION][j];
    cmd->velocity.data[j] = out[OUT_VELOCITY][j];
    cmd->kp.data[j] = out[OUT_KP][j];
    cmd->kd.data[j] = out[OUT_KD][j];
    cmd->feedforward_voltage.data[j] = out[OUT_FEEDFORWARD][j];
  }
  /* the stamp step since the last commanded state (not for the same stamp again) */
  if (loop->last_commanded >= 0 && ns != loop->last_commanded) {
    double step = (double)(ns - loop->last_commanded);
    loop->step_ns_sum += step;
    loop->step_ns_max = step > loop->step_ns_max ? step : loop->step_ns_max;
    loop->step_count += 1;
  }
  loop->last_commanded = ns;
  loop->commands += 1;
  if (rcl_publish((const rcl_publisher_t *)loop->publisher, cmd, NULL) != RCL_RET_OK) {
    rcl_reset_error();    /* the publisher is gone (the node tears down): stop quietly */
    return -1;
  }
  return 0;
}

static void safe(double out[ROWS][M])
{
  memset(out, 0, sizeof(double) * ROWS * M);   /* mode 0 = VOLTAGE, 0 V */
}

static int step(bb_controller_loop *loop, biobiped_msgs__msg__MotorCommands *cmd, const sample_t *joints,
                const sample_t *motors)
{
  int64_t started = steady_ns();
  double state[4 * M], out[ROWS][M];
  int64_t ns = joints->ns;
  memcpy(state, joints->position, sizeof(double) * M);
  memcpy(state + M, joints->velocity, sizeof(double) * M);
  memcpy(state + 2 * M, motors->position, sizeof(double) * M);
  memcpy(state + 3 * M, motors->velocity, sizeof(double) * M);
  double t = loop->t_start < 0 ? 0.0 : (double)(ns - loop->t_start) * 1e-9;
  int32_t status = loop->law(loop->time, loop->samples, loop->position, loop->velocity, loop->torque, t, state,
                             loop->params, M, &out[0][0]);
  if (status == 0) {
    if (loop->t_start < 0) {
      loop->t_start = ns;
    }
    loop->fault = 0;
  } else {
    memcpy(loop->fault_state, state, sizeof(state));
    loop->fault = status;
    loop->safe_commands += 1;
  }
  int ret = publish(loop, cmd, (const double (*)[M])out, ns);
  double elapsed = (double)(steady_ns() - started);
  loop->compute_ns_sum += elapsed;
  loop->compute_ns_max = elapsed > loop->compute_ns_max ? elapsed : loop->compute_ns_max;
  loop->compute_count += 1;
  if (elapsed > (double)loop->period_ns) {
    loop->overruns += 1;
  }
  return ret;
}

int64_t bb_controller_loop_size(void)
{
  return (int64_t)sizeof(bb_controller_loop);
}

void bb_controller_loop_layout(int64_t out[BB_LAYOUT])
{
  const int64_t layout[BB_LAYOUT] = {BB_MOTORS, ROWS, OUT_MODE, OUT_VOLTAGE, OUT_POSITION, OUT_VELOCITY,
                                     OUT_KP, OUT_KD, OUT_FEEDFORWARD, BB_STALE};
  memcpy(out, layout, sizeof(layout));
}

/* what bb_controller_loop_init makes and bb_controller_loop_fini takes down */
typedef struct {
  rcl_subscription_t subs[3];   /* /joint_states, /biobiped/motor_states, /clock (sim time only) */
  int nsubs;
  rcl_wait_set_t ws;
  sensor_msgs__msg__JointState js;
  biobiped_msgs__msg__MotorStates ms;
  rosgraph_msgs__msg__Clock clock_msg;
  biobiped_msgs__msg__MotorCommands cmd;
  int have_js, have_ms, have_clock, have_cmd;
} impl_t;

static void release(bb_controller_loop *loop, impl_t *impl)
{
  rcl_node_t *node = (rcl_node_t *)loop->node;
  for (int i = 0; i < 3; ++i) {
    if (rcl_subscription_is_valid(&impl->subs[i])) {
      IGNORE(rcl_subscription_fini(&impl->subs[i], node));
    }
  }
  rcl_reset_error();
  if (impl->ws.impl != NULL) {
    IGNORE(rcl_wait_set_fini(&impl->ws));
  }
  if (impl->have_js) {
    sensor_msgs__msg__JointState__fini(&impl->js);
  }
  if (impl->have_ms) {
    biobiped_msgs__msg__MotorStates__fini(&impl->ms);
  }
  if (impl->have_clock) {
    rosgraph_msgs__msg__Clock__fini(&impl->clock_msg);
  }
  if (impl->have_cmd) {
    biobiped_msgs__msg__MotorCommands__fini(&impl->cmd);
  }
  rcl_reset_error();
  free(impl);
}

int32_t bb_controller_loop_init(bb_controller_loop *loop)
{
  rcl_node_t *node = (rcl_node_t *)loop->node;
  const char *topics[3] = {"/joint_states", "/biobiped/motor_states", "/clock"};
  const rosidl_message_type_support_t *types[3] = {
    ROSIDL_GET_MSG_TYPE_SUPPORT(sensor_msgs, msg, JointState),
    ROSIDL_GET_MSG_TYPE_SUPPORT(biobiped_msgs, msg, MotorStates),
    ROSIDL_GET_MSG_TYPE_SUPPORT(rosgraph_msgs, msg, Clock)};
  loop->error[0] = '\0';
  loop->impl = NULL;
  impl_t *impl = (impl_t *)calloc(1, sizeof(impl_t));
  if (impl == NULL) {
    snprintf(loop->error, BB_TEXT, "out of memory");
    return -1;
  }
  for (int i = 0; i < 3; ++i) {
    impl->subs[i] = rcl_get_zero_initialized_subscription();
  }
  impl->ws = rcl_get_zero_initialized_wait_set();
  impl->nsubs = loop->use_sim_time ? 3 : 2;
  impl->have_js = sensor_msgs__msg__JointState__init(&impl->js);
  impl->have_ms = biobiped_msgs__msg__MotorStates__init(&impl->ms);
  impl->have_clock = rosgraph_msgs__msg__Clock__init(&impl->clock_msg);
  impl->have_cmd = init_command(&impl->cmd, loop->motor_names) == 0;
  if (!impl->have_js || !impl->have_ms || !impl->have_clock || !impl->have_cmd) {
    snprintf(loop->error, BB_TEXT, "could not allocate the messages");
    release(loop, impl);
    return -1;
  }
  for (int i = 0; i < impl->nsubs; ++i) {
    rcl_subscription_options_t options = rcl_subscription_get_default_options();
    options.qos.history = RMW_QOS_POLICY_HISTORY_KEEP_LAST;
    options.qos.depth = (size_t)(i < 2 ? loop->state_depth : loop->clock_depth);
    options.qos.reliability = RMW_QOS_POLICY_RELIABILITY_RELIABLE;
    options.qos.durability = RMW_QOS_POLICY_DURABILITY_VOLATILE;
    if (rcl_subscription_init(&impl->subs[i], node, types[i], topics[i], &options) != RCL_RET_OK) {
      fail(loop, topics[i]);
      release(loop, impl);
      return -1;
    }
  }
  if (rcl_wait_set_init(&impl->ws, (size_t)impl->nsubs, 0, 0, 0, 0, 0, (rcl_context_t *)loop->context,
                        rcl_get_default_allocator()) != RCL_RET_OK) {
    fail(loop, "wait set");
    release(loop, impl);
    return -1;
  }
  loop->impl = impl;
  return 0;
}

void bb_controller_loop_fini(bb_controller_loop *loop)
{
  if (loop->impl != NULL) {
    release(loop, (impl_t *)loop->impl);
    loop->impl = NULL;
  }
}

/* The newest /clock message taken (if any) as the node clock's ROS time. */
static void take_clock(bb_controller_loop *loop, impl_t *impl)
{
  int64_t latest = -1;
  while (rcl_take(&impl->subs[2], &impl->clock_msg, NULL, NULL) == RCL_RET_OK) {
    latest = (int64_t)impl->clock_msg.clock.sec * 1000000000LL + impl->clock_msg.clock.nanosec;
  }
  rcl_reset_error();
  if (latest >= 0) {
    IGNORE(rcl_set_ros_time_override((rcl_clock_t *)loop->clock, latest));
    rcl_reset_error();
  }
}

void bb_controller_loop_drain(bb_controller_loop *loop)
{
  impl_t *impl = (impl_t *)loop->impl;
  if (impl == NULL) {
    return;
  }
  while (rcl_take(&impl->subs[0], &impl->js, NULL, NULL) == RCL_RET_OK) {
  }
  while (rcl_take(&impl->subs[1], &impl->ms, NULL, NULL) == RCL_RET_OK) {
  }
  rcl_reset_error();
  if (loop->use_sim_time) {
    take_clock(loop, impl);
  }
}

int32_t bb_controller_loop_run(bb_controller_loop *loop)
{
  impl_t *impl = (impl_t *)loop->impl;
  if (impl == NULL) {
    snprintf(loop->error, BB_TEXT, "bb_controller_loop_run before bb_controller_loop_init");
    return -1;
  }
  rcl_node_t *node = (rcl_node_t *)loop->node;
  int nsubs = impl->nsubs;
  int result = 0;
  loop->error[0] = '\0';
  if (loop->use_sim_time) {
    take_clock(loop, impl);
  }
  sample_t joints = {.ns = -1}, motors = {.ns = -1};
  int again = 0;
  int64_t fresh = node_now(loop);
  int64_t tick = fresh;       /* staleness is checked once per period of the node's clock (sim time: /clock) */
  const char *logger = rcl_node_get_logger_name(node);
  while (!loop->stop) {
    IGNORE(rcl_wait_set_clear(&impl->ws));
    for (int i = 0; i < nsubs; ++i) {
      IGNORE(rcl_wait_set_add_subscription(&impl->ws, &impl->subs[i], NULL));
    }
    rcl_ret_t waited = rcl_wait(&impl->ws, loop->period_ns);
    if (waited != RCL_RET_OK && waited != RCL_RET_TIMEOUT) {
      result = fail(loop, "wait");
      break;
    }
    if (loop->use_sim_time) {
      take_clock(loop, impl);
    }
    /* one message at a time, joints then motors, as the Python node's callbacks take them */
    for (;;) {
      int took = 0;
      for (int which = 0; which < 2; ++which) {
        sample_t got;
        if (which == 0) {
          if (rcl_take(&impl->subs[0], &impl->js, NULL, NULL) != RCL_RET_OK) {
            continue;
          }
          took = 1;
          if (sample_of(loop, logger, "/joint_states", &impl->js.header.stamp, &impl->js.name, &impl->js.position,
                        &impl->js.velocity, loop->joint_names, &got) != 0) {
            continue;
          }
          if (got.ns == loop->last_commanded) {
            again = 1;
          }
          joints = got;
        } else {
          if (rcl_take(&impl->subs[1], &impl->ms, NULL, NULL) != RCL_RET_OK) {
            continue;
          }
          took = 1;
          if (sample_of(loop, logger, "/biobiped/motor_states", &impl->ms.header.stamp, &impl->ms.name,
                        &impl->ms.position, &impl->ms.velocity, loop->motor_names, &got) != 0) {
            continue;
          }
          motors = got;
        }
        if (joints.ns >= 0 && joints.ns == motors.ns && (joints.ns != loop->last_commanded || again)) {
          again = 0;
          fresh = node_now(loop);
          if (step(loop, &impl->cmd, &joints, &motors) != 0) {
            loop->stop = 1;
          }
        }
      }
      rcl_reset_error();
      if (!took || loop->stop) {
        break;
      }
    }
    int64_t now = node_now(loop);
    if (now - tick < loop->period_ns) {
      continue;
    }
    tick = now;
    if (!loop->stop && now - fresh > loop->stale_ns) {
      double out[ROWS][M];
      safe(out);
      loop->fault = BB_STALE;
      loop->safe_commands += 1;
      int64_t ns = joints.ns >= 0 ? joints.ns : 0;
      if (publish(loop, &impl->cmd, (const double (*)[M])out, ns) != 0) {
        loop->stop = 1;
      }
    }
  }
  return result;
}

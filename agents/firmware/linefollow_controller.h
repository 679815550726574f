/*
 * linefollow_controller.h - the C interface of a line-following controller for linefollow-env.
 *
 * `linefollow sil CONTROLLER.c --route ROUTE` compiles CONTROLLER.c with the system's `cc` into a
 * shared library and runs it, in a child process, as the robot's controller in the simulator:
 * every 20 ms control step the simulator passes the 8-bit reading (and the encoder wheel speeds
 * and the time) to lf_step and applies what it returns. The controller is written as it would
 * be for the microcontroller: no Python, no simulator types, only this header.
 *
 * A controller defines the two functions below (C linkage):
 *
 *   void *lf_init(const lf_config *config, int32_t *output_kind);
 *       Called once per run, before the first step. Set *output_kind to one of LF_OUTPUT_* and
 *       return a pointer to the controller's state (a static struct, or memory it allocates;
 *       the controller owns it, the simulator only passes it back). Return NULL to refuse.
 *
 *   int32_t lf_step(void *state, const lf_input *input, lf_output *output);
 *       Called once per control step, step 0 first. Write output->level (LF_OUTPUT_LEVEL3/5:
 *       a manoeuvre level in -3..3 or -5..5; negative turns left, 0 straight) or
 *       output->duty_left and output->duty_right (LF_OUTPUT_DUTY: PWM duties in [-1, 1]).
 *       Return 0; any other value reports an error of the controller and ends the run.
 *
 * The simulator ends the run and reports the step number when the controller crashes (the
 * child process dies), returns an error, leaves its output unset, returns a NaN or
 * out-of-range command, or spends more CPU time in one lf_step than the budget
 * (`--budget-ms`, default 1 ms).
 */
#ifndef LINEFOLLOW_CONTROLLER_H
#define LINEFOLLOW_CONTROLLER_H

#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

/** Version of this interface (the simulator compiles every controller against this header). */
#define LF_INTERFACE_VERSION 1

/** What lf_step's output means (set by lf_init). */
#define LF_OUTPUT_DUTY 0   /**< output->duty_left, output->duty_right: PWM duties in [-1, 1] */
#define LF_OUTPUT_LEVEL3 3 /**< output->level in -3..3: the 3-manoeuvre mode's commands */
#define LF_OUTPUT_LEVEL5 5 /**< output->level in -5..5: the 5-manoeuvre mode's commands */

/** The robot, for controllers that need it (all SI units). */
typedef struct {
    double dt_s;           /**< control step (s): lf_step is called every dt_s of simulated time */
    double wheel_radius_m; /**< wheel radius (m) */
    double track_width_m;  /**< distance between the wheels (m) */
    double cruise_duty;    /**< both wheels' duty of the manoeuvre modes' "straight" */
} lf_config;

/** What the robot knows at a control step. */
typedef struct {
    /** The IR array: bit 7 (most significant) is sensor 0, the leftmost; 1 = the sensor sees
     *  the line. 0x18 (00011000) is the line under the two middle sensors; 0x00 is line lost. */
    uint8_t reading;
    /** Step number, 0 at the first call after the start. */
    uint32_t step;
    /** Time since the start (s) = step * dt_s. */
    double time_s;
    /** Encoder wheel speeds (m/s, forward positive), as measured at this step. */
    double wheel_speed_left_m_s;
    double wheel_speed_right_m_s;
} lf_input;

/** The command of a control step (which field counts is set by lf_init's output_kind). */
typedef struct {
    double duty_left;  /**< LF_OUTPUT_DUTY: left wheel's PWM duty in [-1, 1] */
    double duty_right; /**< LF_OUTPUT_DUTY: right wheel's PWM duty in [-1, 1] */
    int32_t level;     /**< LF_OUTPUT_LEVEL3/5: manoeuvre level, negative = left */
} lf_output;

void *lf_init(const lf_config *config, int32_t *output_kind);
int32_t lf_step(void *state, const lf_input *input, lf_output *output);

#ifdef __cplusplus
}
#endif

#endif /* LINEFOLLOW_CONTROLLER_H */

/* table_memory: the controller of table_memory.h (see there). */
#include <stdint.h>

#include "table_memory.h"

void lf_reset(lf_state_t *state) { state->last_command = LF_STRAIGHT; }

uint8_t lf_control(uint8_t reading, lf_state_t *state) {
    /* A state that is no command (memory corrupted) restarts straight. */
    uint8_t last = state->last_command < LF_NUM_COMMANDS ? state->last_command : LF_STRAIGHT;
    uint8_t next = LF_NEXT[last][reading];
    state->last_command = next;
    return next;
}

double lf_duty(uint8_t command, int wheel) {
    if (command >= LF_NUM_COMMANDS || wheel < 0 || wheel > 1) return 0.0;
    return (double)LF_DUTY_Q15[command][wheel] / (double)LF_DUTY_SCALE;
}

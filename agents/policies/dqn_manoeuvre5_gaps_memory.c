/* dqn_manoeuvre5_gaps_memory: the controller of dqn_manoeuvre5_gaps_memory.h (see there). */
#include <stdint.h>

#include "dqn_manoeuvre5_gaps_memory.h"

void lf_reset(lf_state_t *state) {
    state->current = LF_NO_CLASS;
    state->previous = 0;
    state->last_command = LF_STRAIGHT;
}

uint8_t lf_control(uint8_t reading, lf_state_t *state) {
    uint8_t c = LF_CLASS[reading];
    /* A state that is no class or command (memory corrupted) restarts. */
    if (state->previous >= LF_NUM_CLASSES || state->last_command >= LF_NUM_COMMANDS ||
        (state->current >= LF_NUM_CLASSES && state->current != LF_NO_CLASS)) {
        lf_reset(state);
    }
    if (c == LF_CROSSING) {
        state->last_command = LF_STRAIGHT;
        return LF_STRAIGHT;
    }
    if (state->current != LF_NO_CLASS && c != state->current) state->previous = state->current;
    state->current = c;
    state->last_command = LF_NEXT[c][state->previous][state->last_command];
    return state->last_command;
}

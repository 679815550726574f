/*
 * The paper's 5-manoeuvre mode as a microcontroller runs it: a switch on the 8-bit reading.
 *
 * Levels (negative = turn left, towards a line seen left of centre):
 *   0 straight, 1 slow, 2 mid, 3 mid-fast, 4 fast, 5 sharp.
 * The line's position is c = (mean index of the lit sensors) - 3.5, in sensor pitches, sensor 0
 * the leftmost (the reading's bit 7). On the half-sensor grid |c| = 0, 0.5, ..., 3.5 (one sensor
 * or two neighbours lit) the mode's table gives 0, 1, 1, 2, 3, 4, 4, 5; those readings are the
 * switch's cases. A reading with two or more separate runs of lit sensors (a crossing or a
 * junction, e.g. 01100110) goes straight through, as competition rules require at crossings. Any
 * other reading (three or more neighbouring sensors, at a corner or square on a crossing line)
 * takes the level of the nearest grid point, ties to the milder level, computed in integers;
 * 00000000 (line lost) repeats the last command. The simulator's Python 5-mode
 * (linefollow_agents.manoeuvre) is the same rule: a test runs both on the paper's four routes.
 *
 * Build and run: linefollow sil agents/firmware/manoeuvre5.c --route route1
 */
#include <stdint.h>

#include "linefollow_controller.h"

typedef struct {
    int32_t last_level; /* repeated while the line is lost */
} manoeuvre5_state;

static manoeuvre5_state the_state;

/* Level of |c| on the half-sensor grid, index 2|c| = 0..7. */
static const int32_t GRID_LEVEL[8] = {0, 1, 1, 2, 3, 4, 4, 5};

/* Separate runs of lit sensors: the run starts, bits lit whose left neighbour is dark. */
static int32_t separate_runs(uint8_t reading) {
    uint8_t starts = (uint8_t)(reading & ~(reading >> 1));
    int32_t runs = 0;
    for (; starts; starts &= (uint8_t)(starts - 1)) ++runs;
    return runs;
}

/* Readings off the grid: straight through a crossing, else the nearest grid point of |c|, ties
 * to the milder level. */
static int32_t level_of_any_reading(uint8_t reading) {
    if (separate_runs(reading) >= 2) return 0;
    int32_t lit = 0, index_sum = 0;
    for (int32_t sensor = 0; sensor < 8; ++sensor) {
        if (reading & (0x80u >> sensor)) {
            ++lit;
            index_sum += sensor;
        }
    }
    /* 2c = (2 * index_sum - 7 * lit) / lit; the grid index is 2|c| rounded, halves down. */
    int32_t twice_c_num = 2 * index_sum - 7 * lit;
    int32_t magnitude = twice_c_num < 0 ? -twice_c_num : twice_c_num;
    /* ceil(magnitude / lit - 1/2) = ceil((2 magnitude - lit) / (2 lit)), for magnitude >= 0. */
    int32_t numerator = 2 * magnitude - lit, denominator = 2 * lit;
    int32_t grid = numerator <= 0 ? 0 : (numerator + denominator - 1) / denominator;
    int32_t level = GRID_LEVEL[grid > 7 ? 7 : grid];
    return twice_c_num < 0 ? -level : level;
}

void *lf_init(const lf_config *config, int32_t *output_kind) {
    (void)config; /* the levels' duties are the simulator's (the robot's manoeuvre table) */
    the_state.last_level = 0;
    *output_kind = LF_OUTPUT_LEVEL5;
    return &the_state;
}

int32_t lf_step(void *state, const lf_input *input, lf_output *output) {
    manoeuvre5_state *s = (manoeuvre5_state *)state;
    int32_t level;
    switch (input->reading) {
    case 0x00: level = s->last_level; break; /* 00000000: line lost, repeat the last command */
    case 0x18: level = 0; break;             /* 00011000: centred, straight */
    /* line left of centre: turn left */
    case 0x10: level = -1; break; /* 00010000 |c| = 0.5 slow */
    case 0x30: level = -1; break; /* 00110000 |c| = 1.0 slow */
    case 0x20: level = -2; break; /* 00100000 |c| = 1.5 mid */
    case 0x60: level = -3; break; /* 01100000 |c| = 2.0 mid-fast */
    case 0x40: level = -4; break; /* 01000000 |c| = 2.5 fast */
    case 0xC0: level = -4; break; /* 11000000 |c| = 3.0 fast */
    case 0x80: level = -5; break; /* 10000000 |c| = 3.5 sharp */
    /* line right of centre: turn right */
    case 0x08: level = 1; break;  /* 00001000 */
    case 0x0C: level = 1; break;  /* 00001100 */
    case 0x04: level = 2; break;  /* 00000100 */
    case 0x06: level = 3; break;  /* 00000110 */
    case 0x02: level = 4; break;  /* 00000010 */
    case 0x03: level = 4; break;  /* 00000011 */
    case 0x01: level = 5; break;  /* 00000001 */
    default: level = level_of_any_reading(input->reading); break;
    }
    s->last_level = level;
    output->level = level;
    return 0;
}

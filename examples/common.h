/*
 * What the C examples share: a controller created once, outside the loop, with the library's default settings.
 * Included by examples/rt_loop.c and examples/planner_loop.c (found next to them: no extra -I is needed).
 */
#ifndef WHOLEARM_EXAMPLES_COMMON_H
#define WHOLEARM_EXAMPLES_COMMON_H

#include <stdio.h>

#include "wholearm.h"

#define MAX_ACTUATORS 64

/* A controller for the robot file `robot` with the default config, its actuator count (1 to MAX_ACTUATORS) in *n.
 * The config carries the size this program was compiled with; the constructor checks it and this header's ABI
 * version against the library's. On failure it prints "`program`: reason" to stderr and returns NULL. */
static inline WaController *example_controller(const char *program, const char *robot, int *n) {
    char error[512];
    WaConfig config = {.size = sizeof config};
    WaController *c = NULL;
    if (wa_config_default(&config) != WA_OK || wa_controller_new(WA_ABI_VERSION, robot, &config, &c) != WA_OK) {
        wa_last_error(NULL, error, sizeof error);
        fprintf(stderr, "%s: %s\n", program, error);
        return NULL;
    }
    *n = wa_actuator_count(c);
    if (*n <= 0 || *n > MAX_ACTUATORS) {
        fprintf(stderr, "%s: unexpected actuator count %d\n", program, *n);
        wa_controller_free(c);
        return NULL;
    }
    return c;
}

#endif

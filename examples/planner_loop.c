/*
 * A control loop in C where wholearm plans the task as well: an exploration of a tilted straight hole (the tunnel of
 * scenarios/hole-straight.toml) by the pneumatic OctArm, in simulated time against an ideal plant.
 *
 * Once, outside the loop: a controller (wa_controller_new) and an explore planner (wa_planner_explore) built from
 * plain structs: the tunnel's centreline, radius and block, its pose, the depth, speed and standoff. Every period:
 * wa_planner_update writes the controller's command from the measured actuator values, then wa_tick computes the
 * rates, and the plant integrates them. The loop ends when the planner reports WA_PHASE_DONE. It also shows a task
 * refused before the arm moves: a reach 3 m away, beyond the arm's length ("cannot do: ...").
 *
 * Build (from the repository root, after `cargo build --release`):
 *   cc -O2 -std=c11 examples/planner_loop.c -Iinclude target/release/libwholearm_ffi.a -lpthread -ldl -lm \
 *      -o planner_loop
 * Run:
 *   ./planner_loop [robot.toml]     (default scenarios/robots/octarm.toml)
 *
 * Exit status: 0 if the exploration went through its phases to the end and reached its depth with no error code,
 * 1 otherwise, 2 if the robot cannot be loaded or the task is refused.
 */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "common.h"

static const char *phase_name(unsigned phase) {
    static const char *names[] = {"reach", "align", "insert", "dwell", "retract", "approach", "wrap",
                                  "settle", "lift", "hold", "done", "place", "release"};
    return phase < sizeof names / sizeof names[0] ? names[phase] : "?";
}

int main(int argc, char **argv) {
    const char *robot = argc > 1 ? argv[1] : "scenarios/robots/octarm.toml";
    char error[512];
    int n = 0;
    WaController *c = example_controller("planner_loop", robot, &n);
    if (c == NULL) return 2;
    const WaPose identity = {{0.0, 0.0, 0.0}, {0.0, 0.0, 0.0, 1.0}};

    /* A task the arm cannot do is refused before it moves. */
    WaReachTask far = {sizeof(WaReachTask), identity, {{0.0, 0.0, 3.0}, {0.0, 0.0, 0.0, 1.0}}, 0, 0.05};
    WaPlanner *refused = NULL;
    if (wa_planner_reach(c, &far, &refused) == WA_ERR_CANNOT_DO) {
        wa_last_error(NULL, error, sizeof error);
        printf("reach 3 m away: %s\n", error);
    }

    /* The hole: a straight centreline along the tunnel frame's z, through a block, tilted 36.84° about y. */
    const double centreline[] = {0.0, 0.0, -0.15, 0.0, 0.0, 0.15};
    const double tilt = 36.84 * 3.14159265358979323846 / 180.0;
    WaExploreTask task = {
        .size = sizeof(WaExploreTask),
        .base = identity,
        .tunnel_pose = {{0.484, 0.0, 0.994}, {0.0, sin(tilt / 2), 0.0, cos(tilt / 2)}},
        .centreline = centreline,
        .centreline_points = 2,
        .radius = 0.055,
        .block_half_extents = {0.20, 0.20, 0.08},
        .depth = 0.08,
        .speed = 0.02,
        .standoff = 0.03,
        .max_speed = 0.06,
    };
    WaPlanner *planner = NULL;
    if (wa_planner_explore(c, &task, &planner) != WA_OK) {
        wa_last_error(NULL, error, sizeof error);
        fprintf(stderr, "planner_loop: %s\n", error);
        wa_controller_free(c);
        return 2;
    }

    /* Entrance centre and axis of the hole, world frame: for the depth the tip reaches. */
    const double entrance[3] = {0.484 - 0.08 * sin(tilt), 0.0, 0.994 - 0.08 * cos(tilt)};
    const double axis[3] = {sin(tilt), 0.0, cos(tilt)};
    double q[MAX_ACTUATORS], rates[MAX_ACTUATORS];
    int errors = wa_home_actuators(c, q, MAX_ACTUATORS) != WA_OK;
    const double dt = 0.002;
    WaPlanStep step;
    memset(&step, 0, sizeof step);
    WaDiagnostics d = {.size = sizeof d};
    unsigned last = 99;
    double deepest = -1.0;
    long k = 0;
    for (; k < 20000 && !step.done; k++) {
        double t = (double)k * dt;
        if (wa_planner_update(planner, c, t, q, (size_t)n, NULL, &step) != WA_OK) {
            wa_planner_last_error(planner, error, sizeof error);
            fprintf(stderr, "tick %ld: planner: %s\n", k, error);
            errors++;
            break;
        }
        if (step.phase != last) {
            printf("%7.3f s  %s\n", t, phase_name(step.phase));
            last = step.phase;
        }
        int code = wa_tick(c, q, (size_t)n, t, dt, dt, NULL, rates, MAX_ACTUATORS, &d);
        if (code < 0) {
            wa_last_error(c, error, sizeof error);
            fprintf(stderr, "tick %ld: code %d: %s\n", k, code, error);
            errors++;
        }
        for (int i = 0; i < n; i++) q[i] += rates[i] * dt;
        WaPose tip;
        errors += wa_tip_pose(c, q, (size_t)n, &tip) != WA_OK;
        double depth = 0.0;
        for (int i = 0; i < 3; i++) depth += (tip.position[i] - entrance[i]) * axis[i];
        if (depth > deepest) deepest = depth;
    }
    printf("ticks %ld, deepest tip depth %.4f m of %.4f m, errors %d\n", k, deepest, task.depth, errors);
    wa_planner_free(planner);
    wa_controller_free(c);
    int ok = step.done && errors == 0 && deepest >= task.depth - 0.005;
    printf("%s\n", ok ? "explored" : "NOT explored");
    return ok ? 0 : 1;
}

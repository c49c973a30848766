/*
 * A control loop that avoids what a depth sensor sees: a sensor thread produces point-cloud frames while the
 * control thread ticks, through wholearm's double-buffered clouds.
 *
 * The controller holds one cloud (wa_add_cloud); the sensor thread owns a second. For each frame the sensor thread
 * fills its cloud from its own buffer (wa_cloud_set_points: no allocation, O(n)) and marks it ready; the control
 * thread, between two ticks, takes a ready frame with wa_swap_cloud (O(1)), and the sensor thread's cloud then
 * holds the old frame, which it fills next. The control thread never waits for the sensor: it only tries the
 * lock (pthread_mutex_trylock), and ticks on the frame it has when the lock is busy.
 *
 * The scene: a wall in front of the arm, seen as a 40 cm square of points 1 cm apart with 2 mm of noise, sampled
 * again for each frame (a new noise draw, the wall itself still), at FRAME_EVERY ticks; the tip target lies behind
 * it. The arm must stop at the wall: the controller keeps its safe distance (1 cm) from the points.
 *
 * The loop runs on simulated time as fast as it can (no sleeping): this is about the buffering, not the clock (see
 * rt_loop.c for a loop on absolute deadlines).
 *
 * Build (from the repository root, after `cargo build --release -p wholearm-ffi`):
 *   cc -O2 -std=c11 examples/depth_loop.c -Iinclude target/release/libwholearm_ffi.a -lpthread -ldl -lm -o depth_loop
 * Run:
 *   ./depth_loop [robot.toml] [ticks]       (defaults: scenarios/robots/octarm.toml, 3000)
 *
 * Exit status: 0 if no call returned an error code, the sensor delivered frames that the loop swapped in, the wall stopped
 * the arm (its clearance to the points fell below 3 cm, and the tip's centre stayed over 2 cm before the wall) and
 * the body never reached a seen point (each frame's noise may bring one up to ~3 σ nearer than the last frame's, so
 * the seen clearance may dip below the safe distance by that much); 1 otherwise; 2 on bad arguments or a robot that
 * cannot be loaded.
 */
#define _GNU_SOURCE
#include <math.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>

#include "common.h"

#define SIDE 41                 /* points per side of the wall's square */
#define POINTS (SIDE * SIDE)
#define FRAME_EVERY 15          /* ticks between frames: 33 Hz at 500 Hz */
#define NOISE 0.002             /* m, σ per axis */

struct sensor {
    pthread_mutex_t lock;
    pthread_cond_t wake;
    WaCloud *spare;             /* the sensor's cloud: filled here, swapped into the controller by the loop */
    int ready;                  /* 1: `spare` holds a new frame */
    int stop;
    long frames;                /* frames produced */
    double wall[3];             /* centre of the wall, base frame */
    unsigned seed;
    int error;                  /* a failed call in the sensor thread */
};

/* A standard normal deviate (Box–Muller) from the thread's own seed. */
static double gaussian(unsigned *seed) {
    double u = (rand_r(seed) + 1.0) / ((double)RAND_MAX + 2.0), v = (rand_r(seed) + 1.0) / ((double)RAND_MAX + 2.0);
    return sqrt(-2.0 * log(u)) * cos(6.283185307179586 * v);
}

/* The sensor thread: each frame into its own buffer, then into its cloud, then marked ready. */
static void *sensor_main(void *arg) {
    struct sensor *s = arg;
    static double xyz[3 * POINTS];
    pthread_mutex_lock(&s->lock);
    while (!s->stop) {
        while (s->ready && !s->stop) {
            pthread_cond_wait(&s->wake, &s->lock);
        }
        if (s->stop) {
            break;
        }
        pthread_mutex_unlock(&s->lock);
        for (int i = 0; i < POINTS; i++) {
            xyz[3 * i] = s->wall[0] + NOISE * gaussian(&s->seed);
            xyz[3 * i + 1] = s->wall[1] - 0.2 + 0.01 * (i % SIDE) + NOISE * gaussian(&s->seed);
            xyz[3 * i + 2] = s->wall[2] - 0.2 + 0.01 * (i / SIDE) + NOISE * gaussian(&s->seed);
        }
        pthread_mutex_lock(&s->lock);
        /* The loop does not swap while the lock is held here: the cloud is the sensor's alone. */
        if (wa_cloud_set_points(s->spare, xyz, POINTS) != WA_OK) {
            s->error = 1;
        }
        s->ready = 1;
        s->frames++;
    }
    pthread_mutex_unlock(&s->lock);
    return NULL;
}

int main(int argc, char **argv) {
    const char *robot = argc > 1 ? argv[1] : "scenarios/robots/octarm.toml";
    long ticks = argc > 2 ? strtol(argv[2], NULL, 10) : 3000;
    if (ticks <= 0) {
        fprintf(stderr, "depth_loop: ticks must be positive\n");
        return 2;
    }
    int n = 0;
    WaController *c = example_controller("depth_loop", robot, &n);
    if (c == NULL) {
        return 2;
    }
    double q[MAX_ACTUATORS], rates[MAX_ACTUATORS];
    int errors = 0;
    errors += wa_home_actuators(c, q, (size_t)n) != WA_OK;
    WaPose tip;
    errors += wa_tip_pose(c, q, (size_t)n, &tip) != WA_OK;

    /* Two clouds of one capacity: the controller's (empty until the first frame) and the sensor's. */
    WaCloud *held = NULL, *spare = NULL;
    errors += wa_cloud_new("depth", POINTS, 0.004, 0.0, 0, 0.0, &held) != WA_OK;
    errors += wa_cloud_new("depth", POINTS, 0.004, 0.0, 0, 0.0, &spare) != WA_OK;
    size_t index = 0;
    errors += wa_add_cloud(c, &held, &index) != WA_OK;

    struct sensor s = {.spare = spare, .seed = 7};
    pthread_mutex_init(&s.lock, NULL);
    pthread_cond_init(&s.wake, NULL);
    s.wall[0] = tip.position[0] + 0.12;
    s.wall[1] = tip.position[1];
    s.wall[2] = tip.position[2] - 0.05;
    double target[3] = {tip.position[0] + 0.3, tip.position[1], tip.position[2] - 0.05};
    errors += wa_set_tip_position(c, target) != WA_OK;
    pthread_t thread;
    if (pthread_create(&thread, NULL, sensor_main, &s) != 0) {
        fprintf(stderr, "depth_loop: cannot start the sensor thread\n");
        return 1;
    }

    const double dt = 0.002;
    long swapped = 0, busy = 0, fallbacks = 0;
    double least = INFINITY;
    for (long k = 0; k < ticks; k++) {
        /* Between ticks: take a new frame if one is ready and the sensor is not writing (never wait). */
        if (k % FRAME_EVERY == 0) {
            if (pthread_mutex_trylock(&s.lock) == 0) {
                if (s.ready) {
                    errors += wa_swap_cloud(c, index, s.spare) != WA_OK;
                    s.ready = 0;
                    swapped++;
                    pthread_cond_signal(&s.wake);
                }
                pthread_mutex_unlock(&s.lock);
            } else {
                busy++;
            }
        }
        WaDiagnostics d = {.size = sizeof d};
        int code = wa_tick(c, q, (size_t)n, (double)k * dt, dt, dt, NULL, rates, (size_t)n, &d);
        if (code < 0) { /* WA_LIMITS_ACTIVE and WA_FALLBACK are rates too */
            errors++;
            continue;
        }
        fallbacks += code == WA_FALLBACK;
        if (swapped > 0 && d.min_clearance < least) {
            least = d.min_clearance;
        }
        for (int i = 0; i < n; i++) {
            q[i] += rates[i] * dt;
        }
    }
    pthread_mutex_lock(&s.lock);
    s.stop = 1;
    pthread_cond_signal(&s.wake);
    pthread_mutex_unlock(&s.lock);
    pthread_join(thread, NULL);
    errors += s.error;
    wa_tip_pose(c, q, (size_t)n, &tip);
    printf("frames %ld produced, %ld swapped in (%ld tries found the sensor writing)\n", s.frames, swapped, busy);
    printf("least clearance %.4f m to the points (safe distance 0.01 m)\n", least);
    printf("tip stopped %.4f m before the wall's mean plane; target %.3f m behind it\n", s.wall[0] - tip.position[0],
           target[0] - s.wall[0]);
    /* The seen clearance moves with each frame's noise (a point up to ~3 σ nearer than the last frame's): it may
     * dip below the safe distance by that much, and the controller pushes back; it must never reach a point. */
    printf("fallbacks %ld, errors %d\n", fallbacks, errors);
    wa_cloud_free(s.spare);
    wa_controller_free(c);
    double stop = s.wall[0] - tip.position[0];
    int ok = errors == 0 && swapped > 2 && least < 0.03 && least > 0.0 && stop > 0.02;
    return ok ? 0 : 1;
}

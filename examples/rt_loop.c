/*
 * A fixed-period control loop in C around wholearm's controller, against a simulated plant with a tip tracker.
 *
 * The loop wakes on absolute deadlines (clock_nanosleep with TIMER_ABSTIME, so lateness does not accumulate),
 * "measures" the plant, calls wa_tick, and "applies" the rates: the plant integrates them over one period. The
 * task is a tip position the arm can reach (the tip of a bent shape computed with wa_tip_pose).
 *
 * The simulated arm is not its model: its true tip sags below the model's tip (wa_tip_pose of the actuator values)
 * by SAG_PER_REACH times the tip's horizontal reach, as a heavy arm's would (more the farther it leans out). A simulated tracker
 * samples the true tip at TRACKER_HZ and delivers each sample TRACKER_LATENCY later, stamped with the time it was
 * taken; every tick passes the latest delivered sample to wa_tick (WaSensors), on the clock of wa_tick's `time`
 * (here the simulated time, k * dt). The controller compares each sample with its model at the sample's time and
 * corrects the task's error by the offset, so the true tip converges to the goal, which the model alone would miss
 * by the sag. Every 10 % of the run it prints the true tip's error and the model error the controller measures.
 *
 * At the end it reports the tick latency (the wa_tick call), the wake-up jitter (how late each period started),
 * deadline misses (a period whose work ended after the next period's start), the sag at the goal (the error of the
 * model alone), the estimated model error, and the final error of the true tip.
 *
 * Build (from the repository root, after `cargo build --release`):
 *   cc -O2 -std=c11 examples/rt_loop.c -Iinclude target/release/libwholearm_ffi.a -lpthread -ldl -lm -o rt_loop
 * Run:
 *   ./rt_loop [robot.toml] [ticks] [rate_hz] [--fifo] [--live ADDR]
 * (defaults: scenarios/robots/octarm.toml, 2500 ticks, 500 Hz). --fifo asks for SCHED_FIFO priority 80 and locked
 * memory, as a real-time deployment would (needs CAP_SYS_NICE; the loop runs without it otherwise). --live ADDR
 * (e.g. 127.0.0.1:8765) serves the loop to Foxglove while it runs: it needs the library built with
 * `cargo build --release -p wholearm-ffi --features live` and this file compiled with -DWHOLEARM_LIVE.
 *
 * Exit status: 0 if the true tip converged (within 2 mm of the goal, while the sag at the goal is over 1 cm and the
 * controller's estimate of it within 1 mm) with no error code from any call, 1 otherwise, 2 on bad arguments or a
 * robot that cannot be loaded.
 */
#define _GNU_SOURCE
#include <math.h>
#include <sched.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/mman.h>
#include <time.h>

#include "common.h"

static double seconds(const struct timespec *t) { return (double)t->tv_sec + 1e-9 * (double)t->tv_nsec; }

static void advance(struct timespec *t, long ns) {
    t->tv_nsec += ns;
    while (t->tv_nsec >= 1000000000L) {
        t->tv_nsec -= 1000000000L;
        t->tv_sec += 1;
    }
}

/* The simulated arm's sag: m below the model's tip per m of horizontal reach. */
#define SAG_PER_REACH 0.15
/* The tracker: samples per second, and the delay from a sample to its delivery, s. */
#define TRACKER_HZ 100.0
#define TRACKER_LATENCY 0.004

/* The true tip: the model's, lowered by the sag of its horizontal reach. */
static void true_tip(const WaPose *model, WaPose *out) {
    double x = model->position[0], y = model->position[1];
    *out = *model;
    out->position[2] -= SAG_PER_REACH * sqrt(x * x + y * y);
}

static double distance(const double *a, const double *b) {
    double e = 0.0;
    for (int i = 0; i < 3; i++) e += (a[i] - b[i]) * (a[i] - b[i]);
    return sqrt(e);
}

static int compare(const void *a, const void *b) {
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

/* The p-quantile of n sorted samples. */
static double quantile(const double *sorted, size_t n, double p) {
    if (n == 0) return 0.0;
    size_t i = (size_t)(p * (double)(n - 1) + 0.5);
    return sorted[i < n ? i : n - 1];
}

int main(int argc, char **argv) {
    const char *robot = "scenarios/robots/octarm.toml";
    long ticks = 2500;
    double rate = 500.0;
    int fifo = 0, positional = 0;
    const char *live = NULL;
    for (int i = 1; i < argc; i++) {
        if (strcmp(argv[i], "--fifo") == 0) {
            fifo = 1;
        } else if (strcmp(argv[i], "--live") == 0 && i + 1 < argc) {
            live = argv[++i];
        } else if (positional == 0) {
            robot = argv[i], positional++;
        } else if (positional == 1) {
            ticks = strtol(argv[i], NULL, 10), positional++;
        } else if (positional == 2) {
            rate = strtod(argv[i], NULL), positional++;
        } else {
            fprintf(stderr, "usage: %s [robot.toml] [ticks] [rate_hz] [--fifo] [--live ADDR]\n", argv[0]);
            return 2;
        }
    }
    if (ticks < 1 || ticks > 100000000L || !(rate >= 1.0 && rate <= 100000.0)) {
        fprintf(stderr, "rt_loop: ticks must be 1 to 1e8 and rate 1 to 1e5 Hz (got %ld, %g)\n", ticks, rate);
        return 2;
    }
    if (fifo) {
        struct sched_param sp = {.sched_priority = 80};
        int ok = sched_setscheduler(0, SCHED_FIFO, &sp) == 0 && mlockall(MCL_CURRENT | MCL_FUTURE) == 0;
        printf("SCHED_FIFO and locked memory: %s\n", ok ? "yes" : "not permitted, running without");
    }

    printf("wholearm %s (C ABI %u), robot %s, %ld ticks at %.0f Hz\n", wa_version(), (unsigned)wa_abi_version(), robot,
           ticks, rate);
    char error[512];
    /* The config (in example_controller) and the diagnostics carry the size this program was compiled with. */
    int n = 0;
    WaController *c = example_controller("rt_loop", robot, &n);
    if (c == NULL) return 2;
    if (live != NULL) {
#ifdef WHOLEARM_LIVE
        /* Outside the real-time section: it allocates and starts the server's threads. */
        uint16_t port = 0;
        if (wa_live_start(c, live, 1.0 / rate, &port) != WA_OK) {
            wa_last_error(c, error, sizeof error);
            fprintf(stderr, "rt_loop: --live %s: %s\n", live, error);
            wa_controller_free(c);
            return 2;
        }
        printf("live view at port %u (Foxglove: Open connection -> Foxglove WebSocket)\n", (unsigned)port);
#else
        fprintf(stderr, "rt_loop: --live needs this file compiled with -DWHOLEARM_LIVE\n");
        wa_controller_free(c);
        return 2;
#endif
    }

    /* The plant starts at home. The goal: the tip of the shape where the first actuator of every section has
     * gone 4 % of the way from home to its upper travel limit (a bend), so it is reachable by construction. */
    double q[MAX_ACTUATORS], goal_q[MAX_ACTUATORS], rates[MAX_ACTUATORS], lo[MAX_ACTUATORS], hi[MAX_ACTUATORS];
    int errors = 0;
    errors += wa_home_actuators(c, q, MAX_ACTUATORS) != WA_OK;
    errors += wa_actuator_limits(c, lo, hi, NULL, MAX_ACTUATORS) != WA_OK;
    for (int i = 0; i < n; i++) goal_q[i] = q[i];
    for (int s = 0; s < n / 3; s++) goal_q[3 * s] = q[3 * s] + 0.04 * (hi[3 * s] - q[3 * s]);
    WaPose goal;
    if (wa_tip_pose(c, goal_q, (size_t)n, &goal) != WA_OK) {
        wa_last_error(c, error, sizeof error);
        fprintf(stderr, "rt_loop: goal: %s\n", error);
        wa_controller_free(c);
        return 2;
    }
    errors += wa_set_tip_position(c, goal.position) != WA_OK;
    printf("goal tip position (%.4f, %.4f, %.4f) m\n", goal.position[0], goal.position[1], goal.position[2]);
    /* How far the true tip is from the goal when the model's tip is on it: what the loop must correct. */
    WaPose sagged;
    true_tip(&goal, &sagged);
    double sag = distance(sagged.position, goal.position);
    printf("sag at the goal %.6f m (the model alone would miss it by that)\n", sag);

    double *latency = calloc((size_t)ticks, sizeof(double));
    double *jitter = calloc((size_t)ticks, sizeof(double));
    if (!latency || !jitter) return 2;
    const long period_ns = (long)(1e9 / rate + 0.5);
    const double dt = (double)period_ns * 1e-9;
    long misses = 0, fallbacks = 0, faults = 0;
    /* Ticks per fault the monitor reported. */
    static const struct { unsigned bit; const char *name; } fault_kinds[] = {
        {WA_FAULT_MEASUREMENT_INCONSISTENT, "measurement_inconsistent"},
        {WA_FAULT_ACTUATOR_STALLED, "actuator_stalled"},
        {WA_FAULT_LATE_TICK, "late_tick"},
        {WA_FAULT_OUTSIDE_TRAVEL, "outside_travel"},
        {WA_FAULT_INSIDE_SAFE_DISTANCE, "inside_safe_distance"},
        {WA_FAULT_PENETRATION, "penetration"},
        {WA_FAULT_OBSTACLE_APPROACHING, "obstacle_approaching"},
        {WA_FAULT_SENSOR_DISAGREES, "sensor_disagrees"},
        {WA_FAULT_SENSOR_SILENT, "sensor_silent"},
        {WA_FAULT_SENSOR_REJECTED, "sensor_rejected"},
    };
    enum { FAULT_KINDS = sizeof fault_kinds / sizeof fault_kinds[0] };
    long fault_ticks[FAULT_KINDS] = {0};
    WaDiagnostics d = {.size = sizeof d};
    /* The tracker: the sample taken and not yet delivered, and the latest delivered (passed every tick). */
    WaSensors sensors = {.size = sizeof sensors};
    WaPose pending;
    double pending_time = -1.0, next_sample = 0.0;
    const long report_every = ticks >= 10 ? ticks / 10 : 1;
    struct timespec next, now, before, after, last_measure;
    clock_gettime(CLOCK_MONOTONIC, &next);
    last_measure = next;
    for (long k = 0; k < ticks; k++) {
        advance(&next, period_ns);
        clock_gettime(CLOCK_MONOTONIC, &before);
        double elapsed = k == 0 ? 0.0 : seconds(&before) - seconds(&last_measure);
        last_measure = before;
        /* The tracker samples the true tip now if a sample is due, and delivers what is old enough. */
        double t = (double)k * dt;
        WaPose model, truth;
        errors += wa_tip_pose(c, q, (size_t)n, &model) != WA_OK;
        true_tip(&model, &truth);
        if (t >= next_sample - 1e-9) {
            pending = truth, pending_time = t;
            next_sample += 1.0 / TRACKER_HZ;
        }
        if (pending_time >= 0.0 && t >= pending_time + TRACKER_LATENCY - 1e-9) {
            sensors.has_tip = 1, sensors.tip = pending, sensors.tip_time = pending_time;
            pending_time = -1.0;
        }
        int code = wa_tick(c, q, (size_t)n, t, dt, elapsed, &sensors, rates, MAX_ACTUATORS, &d);
        clock_gettime(CLOCK_MONOTONIC, &after);
        latency[k] = seconds(&after) - seconds(&before);
        if (code < 0) {
            errors++;
            wa_last_error(c, error, sizeof error);
            fprintf(stderr, "tick %ld: code %d: %s\n", k, code, error);
        }
        fallbacks += code == WA_FALLBACK;
        faults += d.faults != 0;
        for (int b = 0; b < FAULT_KINDS; b++) fault_ticks[b] += (d.faults & fault_kinds[b].bit) != 0;
        /* The simulated plant follows the rates for one period. */
        for (int i = 0; i < n; i++) q[i] += rates[i] * dt;
        if (seconds(&after) > seconds(&next)) misses++;
        if (k % report_every == report_every - 1)
            printf("t %.3f s  true tip error %.6f m  model error measured %.6f m (tracker sample %.1f ms old)\n", t,
                   distance(truth.position, goal.position), d.tip_model_error, 1e3 * d.tip_sensor_age);
        clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &next, NULL);
        clock_gettime(CLOCK_MONOTONIC, &now);
        jitter[k] = seconds(&now) - seconds(&next);
    }

    WaPose tip, truth;
    errors += wa_tip_pose(c, q, (size_t)n, &tip) != WA_OK;
    true_tip(&tip, &truth);
    double e = distance(truth.position, goal.position);
    qsort(latency, (size_t)ticks, sizeof(double), compare);
    qsort(jitter, (size_t)ticks, sizeof(double), compare);
    size_t nt = (size_t)ticks;
    printf("tick latency   p50 %.1f us  p99 %.1f us  max %.1f us\n", 1e6 * quantile(latency, nt, 0.5),
           1e6 * quantile(latency, nt, 0.99), 1e6 * latency[nt - 1]);
    printf("wake jitter    p50 %.1f us  p99 %.1f us  max %.1f us\n", 1e6 * quantile(jitter, nt, 0.5),
           1e6 * quantile(jitter, nt, 0.99), 1e6 * jitter[nt - 1]);
    printf("deadline misses %ld of %ld, fallbacks %ld, ticks with faults %ld, errors %d\n", misses, ticks, fallbacks,
           faults, errors);
    if (faults > 0) {
        printf("faults (ticks):");
        for (int b = 0; b < FAULT_KINDS; b++)
            if (fault_ticks[b] > 0) printf(" %s %ld", fault_kinds[b].name, fault_ticks[b]);
        printf("\n");
    }
    printf("estimated model error %.6f m\n", d.tip_model_error);
    printf("final tip error %.6f m\n", e);
    free(latency);
    free(jitter);
#ifdef WHOLEARM_LIVE
    if (live != NULL) {
        uint64_t dropped = 0;
        errors += wa_live_stop(c, &dropped) != WA_OK;
        printf("live view: %llu ticks dropped at its queue\n", (unsigned long long)dropped);
    }
#endif
    wa_controller_free(c);
    /* Converged on the true tip, against a sag large enough to matter, which the controller measured. */
    int converged = e < 0.002 && sag > 0.01 && fabs(d.tip_model_error - sag) < 0.001;
    printf("%s\n", converged && errors == 0 ? "converged" : "NOT converged");
    return converged && errors == 0 ? 0 : 1;
}

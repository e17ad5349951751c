/* Group stepper: one call sets the inputs (and, FMI 2, their derivatives), steps and gets the
 * outputs of many FMI 2.0 / 3.0 Co-Simulation instances (see cosim/engine/group.py, which
 * compiles and loads it).
 *
 * Members are claimed from an atomic counter, by the caller and, if the group has one, by a
 * persistent worker thread, so the two share the members of a round (a worker that wakes
 * late finds them taken; a round never waits for it to wake). With a worker they are claimed
 * costliest first: every SAMPLE_ROUNDS-th round times each member's calls, and the claim order is
 * sorted by those times (smoothed), so the round ends on cheap members and neither thread
 * waits long for the other's last one. After a failure the members after the lowest failing
 * one are skipped and those before it still step, so the lowest failing member is the one a
 * sequential pass would fail at. The order never changes what a member computes. An
 * instance is only ever called by one thread at a time (between group_start and
 * group_finish the caller must not call the members).
 *
 * Waiting (the worker for a round, the caller for the worker) spins for up to `spin_us`
 * microseconds, then sleeps on a condition variable.
 *
 * A round may first compute every input of the pass (`Inputs`, cosim/engine/exchange.py's
 * compute_all in C: the same products and sums in the same order, so the same doubles).
 */
#include <pthread.h>
#include <signal.h>
#include <stdatomic.h>
#include <stdbool.h>
#include <stddef.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

enum { CALL_SET = 1, CALL_DO_STEP = 2, CALL_GET = 3, CALL_TERMINATE = 4, CALL_SET_DERIVATIVES = 5 };
enum { WARNING = 1 };
enum { SAMPLE_ROUNDS = 16 };  /* every this many rounds, the members' calls are timed */

typedef int (*Set2)(void *, const unsigned int *, size_t, const double *);
typedef int (*Get2)(void *, const unsigned int *, size_t, double *);
typedef int (*Step2)(void *, double, double, int);
typedef int (*SetDerivatives2)(void *, const unsigned int *, size_t, const int *, const double *);
typedef int (*Set3)(void *, const unsigned int *, size_t, const double *, size_t);
typedef int (*Get3)(void *, const unsigned int *, size_t, double *, size_t);
typedef int (*Step3)(void *, double, double, bool, bool *, bool *, bool *, double *);

typedef struct {
    int fmi3;
    void *instance;
    void *set_real, *do_step, *get_real;
    const unsigned int *input_refs;
    const double *inputs;
    size_t n_inputs;
    void *set_derivatives;    /* fmi2SetRealInputDerivatives (FMI 2; unused if n_orders is 0) */
    const int *orders;        /* n_orders x n_inputs: 1 ... 1, 2 ... 2, ... */
    const double *derivatives;  /* of order d + 1 at derivatives + d * derivative_stride */
    size_t n_orders, derivative_stride;
    const unsigned int *output_refs;
    double *outputs;
    size_t n_outputs;
    double *time;             /* the component's time (s): step start in doStep, then its end */
    const int *forward_only;  /* noSetFMUStatePriorToCurrentPoint */
    int call, status;         /* out: the failing call (CALL_*) and its FMI status */
} Member;

/* Every input of a pass from the exchange's sample buffer: rows 1 .. shift_rows first take
 * the row above them (the step's history moves down), then the input derivative of order d
 * (d = 0: the value) of input i is the sum over j of weights[d][j][i] * samples[gather[j][i]],
 * added in the order of j (without weights: samples[gather[0][i]], the latest value). */
typedef struct {
    double *samples;          /* rows x columns, row 0 the latest exchanged outputs */
    size_t shift_rows, columns;
    const ptrdiff_t *gather;  /* depth x count flat indices into samples */
    const double *weights;    /* terms x depth x count, or NULL (terms = depth = 1) */
    double *taylor;           /* terms x count: the inputs, then their derivatives */
    size_t terms, depth, count;
} Inputs;

static void compute_inputs(const Inputs *in) {
    for (size_t r = in->shift_rows; r > 0; r--)
        memcpy(in->samples + r * in->columns, in->samples + (r - 1) * in->columns,
               in->columns * sizeof(double));
    const double *s = in->samples;
    const ptrdiff_t *g = in->gather;
    size_t n = in->count;
    if (!in->weights) {
        for (size_t i = 0; i < n; i++) in->taylor[i] = s[g[i]];
        return;
    }
    for (size_t d = 0; d < in->terms; d++) {
        const double *w = in->weights + d * in->depth * n;
        double *out = in->taylor + d * n;
        for (size_t i = 0; i < n; i++) {
            double sum = w[i] * s[g[i]];
            for (size_t j = 1; j < in->depth; j++) sum = sum + w[j * n + i] * s[g[j * n + i]];
            out[i] = sum;
        }
    }
}

typedef struct {
    Member *members;
    int count;
    double time, step;
    atomic_int next;          /* next position of `order` to claim */
    atomic_int failed;        /* lowest failing member, count if none */
    int *order;               /* the members in claim order, costliest first */
    double *cost;             /* per member: the smoothed time of its calls (ns) */
    unsigned rounds;          /* rounds started (the caller's count) */
    int sampling;             /* this round times the members */
    int threaded;
    long spin_ns;
    atomic_uint round;        /* started rounds */
    atomic_uint busy;         /* 1 while the worker may hold a claimed member */
    atomic_int stop;
    atomic_int sleepers;
    pthread_mutex_t lock;
    pthread_cond_t changed;
    pthread_t worker;
} Group;

static int fail(Member *m, int call, int status) {
    m->call = call;
    m->status = status;
    return 1;
}

static int step_member(Member *m, double t, double h) {
    int status;
    if (m->fmi3) {
        bool event = false, terminate = false, early = false;
        double last = t;
        if (m->n_inputs && (status = ((Set3)m->set_real)(m->instance, m->input_refs, m->n_inputs,
                                                         m->inputs, m->n_inputs)) > WARNING)
            return fail(m, CALL_SET, status);
        *m->time = t;
        status = ((Step3)m->do_step)(m->instance, t, h, *m->forward_only != 0, &event, &terminate,
                                     &early, &last);
        if (status > WARNING) return fail(m, CALL_DO_STEP, status);
        if (terminate) return fail(m, CALL_TERMINATE, status);
        *m->time = t + h;
        if (m->n_outputs && (status = ((Get3)m->get_real)(m->instance, m->output_refs, m->n_outputs,
                                                          m->outputs, m->n_outputs)) > WARNING)
            return fail(m, CALL_GET, status);
    } else {
        if (m->n_inputs && (status = ((Set2)m->set_real)(m->instance, m->input_refs, m->n_inputs,
                                                         m->inputs)) > WARNING)
            return fail(m, CALL_SET, status);
        for (size_t d = 0; d < m->n_orders; d++)
            if ((status = ((SetDerivatives2)m->set_derivatives)(
                     m->instance, m->input_refs, m->n_inputs, m->orders + d * m->n_inputs,
                     m->derivatives + d * m->derivative_stride)) > WARNING)
                return fail(m, CALL_SET_DERIVATIVES, status);
        *m->time = t;
        status = ((Step2)m->do_step)(m->instance, t, h, *m->forward_only);
        if (status > WARNING) return fail(m, CALL_DO_STEP, status);
        *m->time = t + h;
        if (m->n_outputs && (status = ((Get2)m->get_real)(m->instance, m->output_refs, m->n_outputs,
                                                          m->outputs)) > WARNING)
            return fail(m, CALL_GET, status);
    }
    return 0;
}

static long now_ns(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return ts.tv_sec * 1000000000L + ts.tv_nsec;
}

static void run_members(Group *g) {
    for (;;) {
        int k = atomic_fetch_add(&g->next, 1);
        if (k >= g->count) return;
        int i = g->order[k];
        if (i > atomic_load(&g->failed)) continue;  /* a sequential pass would not reach it */
        long started = g->sampling ? now_ns() : 0;
        if (step_member(&g->members[i], g->time, g->step)) {
            int lowest = atomic_load(&g->failed);
            while (i < lowest && !atomic_compare_exchange_weak(&g->failed, &lowest, i)) {}
        }
        if (g->sampling) g->cost[i] += 0.25 * ((double)(now_ns() - started) - g->cost[i]);
    }
}

/* After a timed round (no member claimed any more): the claim order by cost, costliest first
 * (insertion sort, stable: equal costs keep their order). */
static void sort_by_cost(Group *g) {
    for (int k = 1; k < g->count; k++) {
        int i = g->order[k], j = k;
        for (; j > 0 && g->cost[g->order[j - 1]] < g->cost[i]; j--) g->order[j] = g->order[j - 1];
        g->order[j] = i;
    }
}

static void relax(void) {
#if defined(__x86_64__) || defined(__i386__)
    __builtin_ia32_pause();
#elif defined(__aarch64__)
    __asm__ __volatile__("yield");
#endif
}

/* Waits until *value != old (or stop): spins, then sleeps; returns the new value. */
static unsigned wait_change(Group *g, atomic_uint *value, unsigned old) {
    long deadline = g->spin_ns ? now_ns() + g->spin_ns : 0;
    for (unsigned k = 1; deadline; k++) {
        unsigned v = atomic_load(value);
        if (v != old || atomic_load(&g->stop)) return v;
        relax();
        if (k % 64 == 0 && now_ns() > deadline) break;
    }
    pthread_mutex_lock(&g->lock);
    atomic_fetch_add(&g->sleepers, 1);
    unsigned v;
    while ((v = atomic_load(value)) == old && !atomic_load(&g->stop))
        pthread_cond_wait(&g->changed, &g->lock);
    atomic_fetch_sub(&g->sleepers, 1);
    pthread_mutex_unlock(&g->lock);
    return v;
}

/* Publishes a change of a watched value (stored before the call): wakes sleepers. */
static void notify(Group *g) {
    if (atomic_load(&g->sleepers)) {
        pthread_mutex_lock(&g->lock);
        pthread_cond_broadcast(&g->changed);
        pthread_mutex_unlock(&g->lock);
    }
}

void group_free(Group *g);

static void *work(void *arg) {
    Group *g = arg;
    unsigned seen = 0;
    for (;;) {
        seen = wait_change(g, &g->round, seen);
        if (atomic_load(&g->stop)) return NULL;
        atomic_store(&g->busy, 1);
        run_members(g);
        atomic_store(&g->busy, 0);
        notify(g);
    }
}

/* A group of `count` members (the array must outlive the group); with `threaded`, a worker
 * thread shares the rounds. NULL if out of memory or the thread cannot start. */
Group *group_new(Member *members, int count, int threaded, double spin_us) {
    Group *g = calloc(1, sizeof *g);
    if (!g) return NULL;
    g->order = malloc(sizeof(int) * (count ? count : 1));
    g->cost = calloc(count ? count : 1, sizeof(double));
    if (!g->order || !g->cost) {
        free(g->order);
        free(g->cost);
        free(g);
        return NULL;
    }
    for (int i = 0; i < count; i++) g->order[i] = i;
    g->members = members;
    g->count = count;
    g->threaded = threaded;
    g->spin_ns = (long)(spin_us * 1e3);
    pthread_mutex_init(&g->lock, NULL);
    pthread_cond_init(&g->changed, NULL);
    if (threaded) {  /* the worker blocks every signal: they go to the caller's thread */
        sigset_t all, old;
        sigfillset(&all);
        pthread_sigmask(SIG_SETMASK, &all, &old);
        int error = pthread_create(&g->worker, NULL, work, g);
        pthread_sigmask(SIG_SETMASK, &old, NULL);
        if (error) {
            g->threaded = 0;
            group_free(g);
            return NULL;
        }
    }
    return g;
}

/* Starts a round: the inputs are computed (unless `inputs` is NULL), then every member is set,
 * stepped from `time` by `step` (s) and read. */
void group_start(Group *g, double time, double step, const Inputs *inputs) {
    if (inputs) compute_inputs(inputs);
    g->time = time;
    g->step = step;
    g->sampling = g->threaded && g->rounds++ % SAMPLE_ROUNDS == 0;
    atomic_store(&g->failed, g->count);
    atomic_store(&g->next, 0);
    if (g->threaded) {
        atomic_fetch_add(&g->round, 1);
        notify(g);
    }
}

/* Steps the members the worker has not claimed, waits for those it has; returns the lowest
 * failing member (its call and status are in the member) or -1. A worker that has not woken
 * up yet is not waited for: it finds nothing left to claim (it sets `busy` before claiming,
 * and every member is claimed before `busy` is read here). */
int group_finish(Group *g) {
    run_members(g);
    while (g->threaded && atomic_load(&g->busy)) wait_change(g, &g->busy, 1);
    if (g->sampling) sort_by_cost(g);
    int failed = atomic_load(&g->failed);
    return failed < g->count ? failed : -1;
}

/* Stops the worker and frees the group. */
void group_free(Group *g) {
    if (!g) return;
    if (g->threaded) {
        atomic_store(&g->stop, 1);
        pthread_mutex_lock(&g->lock);
        pthread_cond_broadcast(&g->changed);
        pthread_mutex_unlock(&g->lock);
        pthread_join(g->worker, NULL);
    }
    pthread_cond_destroy(&g->changed);
    pthread_mutex_destroy(&g->lock);
    free(g->order);
    free(g->cost);
    free(g);
}

/* Gets the outputs of `count` members (nothing else of them is used): the recorder's one call
 * per step for every FMU. Returns the first failing member, or -1. */
int members_get(Member *members, int count) {
    for (int i = 0; i < count; i++) {
        Member *m = &members[i];
        int status = m->fmi3 ? ((Get3)m->get_real)(m->instance, m->output_refs, m->n_outputs, m->outputs,
                                                    m->n_outputs)
                             : ((Get2)m->get_real)(m->instance, m->output_refs, m->n_outputs, m->outputs);
        if (status > WARNING) {
            fail(m, CALL_GET, status);
            return i;
        }
    }
    return -1;
}

/* The per-frame servo loop of the 2D world, compiled.
 *
 * Why: a 10-module creature steps Chipmunk in about 10 us, and the same frame spent as long
 * again in Python calling Chipmunk's accessors once per body and once per joint (read angles,
 * run the P-servo, set the motor rates). This module does exactly that arithmetic in C, in the
 * same order and in IEEE double precision, so the trajectory is bit-identical to the Python
 * loop in env.py (which stays as the fallback and as the reference the tests compare with).
 *
 * It links against nothing: pymunk's cffi module hands over the addresses of the Chipmunk
 * functions and objects, and a ServoLoop keeps the Python objects that own them alive.
 * Built with -ffp-contract=off so no compiler fuses a*b+c into one rounding.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#include <stdint.h>
#include <structmember.h>
#include <time.h>

/* a monotonic clock in seconds, for the benchmark's optional timing of the physics step */
static double now_seconds(void) {
#if defined(CLOCK_MONOTONIC)
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
#else
    struct timespec ts;
    timespec_get(&ts, TIME_UTC);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
#endif
}

typedef struct {
    double x, y;
} Vect; /* layout of cpVect (cpFloat is double in pymunk's build) */

typedef void (*step_fn)(void *, double);
typedef double (*get_double_fn)(void *);
typedef Vect (*get_vect_fn)(void *);
typedef void (*set_double_fn)(void *, double);
typedef void (*set_vect_fn)(void *, Vect);
typedef void (*set_int_fn)(void *, int);

typedef struct {
    PyObject_HEAD
    PyObject *keepalive;
    void *space;
    step_fn step;
    get_double_fn get_angle, get_avel;
    get_vect_fn get_pos, get_vel;
    set_double_fn set_rate;
    set_vect_fn set_pos, set_vel;
    set_double_fn set_angle, set_avel;
    set_int_fn set_iterations;
    Py_ssize_t n_bodies, n_joints, n_osc, n_active;
    void **bodies;
    double *angle;      /* per body: angle + spin*dt (the look-ahead of env.py) */
    Py_ssize_t *parent, *child, *osc;
    double *ref;
    void **motors;
    Py_ssize_t *active; /* oscillators advanced each frame */
    double *amp, *phase, *freq, *off, *state, *target;
    double gain, dt, idt, lim, capw; /* capw = (joint limit + slop) / dt */
    /* sub-stepping: each frame is n_sub Chipmunk steps of h = dt / n_sub, the motor rates
     * held over the frame; after each sub-step the iterations go back to base_iterations
     * (an impact boost lasts one sub-step) and the landing pass runs with h */
    int n_sub, base_iterations;
    double h;
    Py_ssize_t root;
    /* the landing (TOI) pass of landing.py: ground pieces and module shapes */
    int land_on;
    Py_ssize_t n_ground;
    double *gx, *gy, *gk, *gnx, *gny;
    int *kind;
    double *hx, *hy, *rad, *mass, *moment;
    double mu, slop; /* module-ground friction, Box2D's linear slop */
    long long land_events;
    int timing;          /* when set, time every cpSpaceStep (benchmarks only) */
    double step_seconds; /* accumulated time inside cpSpaceStep while timing */
    long long step_calls;
} ServoLoop;

static void *as_pointer(PyObject *o) {
    return PyLong_AsVoidPtr(o);
}

static void servo_dealloc(ServoLoop *self) {
    Py_XDECREF(self->keepalive);
    PyMem_Free(self->bodies);
    PyMem_Free(self->angle);
    PyMem_Free(self->parent);
    PyMem_Free(self->child);
    PyMem_Free(self->osc);
    PyMem_Free(self->ref);
    PyMem_Free(self->motors);
    PyMem_Free(self->active);
    PyMem_Free(self->amp);
    PyMem_Free(self->phase);
    PyMem_Free(self->freq);
    PyMem_Free(self->off);
    PyMem_Free(self->state);
    PyMem_Free(self->target);
    PyMem_Free(self->gx);
    PyMem_Free(self->gy);
    PyMem_Free(self->gk);
    PyMem_Free(self->gnx);
    PyMem_Free(self->gny);
    PyMem_Free(self->kind);
    PyMem_Free(self->hx);
    PyMem_Free(self->hy);
    PyMem_Free(self->rad);
    PyMem_Free(self->mass);
    PyMem_Free(self->moment);
    Py_TYPE(self)->tp_free((PyObject *)self);
}

/* seq as a fast sequence of exactly n items; NULL with an exception otherwise */
static PyObject *fast_of_length(PyObject *seq, Py_ssize_t n, const char *what) {
    PyObject *fast = PySequence_Fast(seq, what);
    if (!fast) return NULL;
    if (PySequence_Fast_GET_SIZE(fast) != n) {
        PyErr_Format(PyExc_ValueError, "%s: expected %zd items, got %zd", what, n,
                     PySequence_Fast_GET_SIZE(fast));
        Py_DECREF(fast);
        return NULL;
    }
    return fast;
}

/* n items of a sequence as doubles / indices in [0, bound) / non-NULL pointers;
 * -1 with an exception on bad input */
static int read_doubles(PyObject *seq, Py_ssize_t n, double *out, const char *what) {
    PyObject *fast = fast_of_length(seq, n, what);
    if (!fast) return -1;
    PyObject **items = PySequence_Fast_ITEMS(fast);
    int rc = 0;
    for (Py_ssize_t i = 0; i < n && rc == 0; i++) {
        out[i] = PyFloat_AsDouble(items[i]);
        if (out[i] == -1.0 && PyErr_Occurred()) rc = -1;
    }
    Py_DECREF(fast);
    return rc;
}

static int read_indices(PyObject *seq, Py_ssize_t n, Py_ssize_t *out, Py_ssize_t bound,
                        const char *what) {
    PyObject *fast = fast_of_length(seq, n, what);
    if (!fast) return -1;
    PyObject **items = PySequence_Fast_ITEMS(fast);
    int rc = 0;
    for (Py_ssize_t i = 0; i < n && rc == 0; i++) {
        out[i] = PyLong_AsSsize_t(items[i]);
        if (out[i] == -1 && PyErr_Occurred()) {
            rc = -1;
        } else if (out[i] < 0 || out[i] >= bound) {
            PyErr_Format(PyExc_IndexError, "%s[%zd] = %zd out of range [0, %zd)", what, i,
                         out[i], bound);
            rc = -1;
        }
    }
    Py_DECREF(fast);
    return rc;
}

static int read_pointers(PyObject *seq, Py_ssize_t n, void **out, const char *what) {
    PyObject *fast = fast_of_length(seq, n, what);
    if (!fast) return -1;
    PyObject **items = PySequence_Fast_ITEMS(fast);
    int rc = 0;
    for (Py_ssize_t i = 0; i < n && rc == 0; i++) {
        out[i] = as_pointer(items[i]);
        if (!out[i]) {
            if (!PyErr_Occurred()) PyErr_Format(PyExc_ValueError, "%s[%zd] is NULL", what, i);
            rc = -1;
        }
    }
    Py_DECREF(fast);
    return rc;
}

#define ALLOC(field, type, n)                                              \
    do {                                                                   \
        self->field = (type *)PyMem_Calloc((n) > 0 ? (size_t)(n) : 1, sizeof(type)); \
        if (!self->field) {                                                \
            PyErr_NoMemory();                                              \
            return -1;                                                     \
        }                                                                  \
    } while (0)

static void reset_oscillators(ServoLoop *self) {
    for (Py_ssize_t i = 0; i < self->n_osc; i++) self->state[i] = 0.0;
    for (Py_ssize_t k = 0; k < self->n_active; k++) {
        Py_ssize_t i = self->active[k];
        self->target[i] = self->amp[i] * sin(self->phase[i]) + self->off[i];
    }
}

static int servo_init(ServoLoop *self, PyObject *args, PyObject *kwds) {
    static char *kwlist[] = {"keepalive", "space", "functions", "bodies", "parent", "child",
                             "ref", "osc", "motors", "oscillators", "active", "gain", "dt",
                             "limit", "slop", "root", "ground", "shapes", "mu", "linear_slop",
                             "substeps", "iterations", NULL};
    PyObject *keepalive, *space, *functions, *bodies, *parent, *child, *ref, *osc, *motors;
    PyObject *oscillators, *active, *ground = Py_None, *shapes = Py_None;
    double gain, dt, lim, slop, mu = 0.0, linear_slop = 0.0;
    Py_ssize_t root;
    int substeps = 1, iterations = 1;
    if (!PyArg_ParseTupleAndKeywords(args, kwds, "OOOOOOOOOOOddddn|OOddii", kwlist, &keepalive,
                                     &space, &functions, &bodies, &parent, &child, &ref, &osc,
                                     &motors, &oscillators, &active, &gain, &dt, &lim, &slop,
                                     &root, &ground, &shapes, &mu, &linear_slop, &substeps,
                                     &iterations))
        return -1;
    if (self->keepalive) {
        PyErr_SetString(PyExc_RuntimeError, "ServoLoop is initialised once");
        return -1;
    }
    if (!(dt > 0.0)) {
        PyErr_SetString(PyExc_ValueError, "dt must be > 0");
        return -1;
    }
    if (substeps < 1 || iterations < 1) {
        PyErr_SetString(PyExc_ValueError, "substeps and iterations must be >= 1");
        return -1;
    }
    void *fns[11];
    if (read_pointers(functions, 11, fns, "functions") < 0) return -1;
    self->step = (step_fn)fns[0];
    self->get_angle = (get_double_fn)fns[1];
    self->get_avel = (get_double_fn)fns[2];
    self->get_pos = (get_vect_fn)fns[3];
    self->get_vel = (get_vect_fn)fns[4];
    self->set_rate = (set_double_fn)fns[5];
    self->set_pos = (set_vect_fn)fns[6];
    self->set_angle = (set_double_fn)fns[7];
    self->set_vel = (set_vect_fn)fns[8];
    self->set_avel = (set_double_fn)fns[9];
    self->set_iterations = (set_int_fn)fns[10];
    self->space = as_pointer(space);
    if (!self->space) {
        if (!PyErr_Occurred()) PyErr_SetString(PyExc_ValueError, "space is NULL");
        return -1;
    }
    self->n_bodies = PySequence_Size(bodies);
    self->n_joints = PySequence_Size(parent);
    self->n_osc = PySequence_Size(oscillators);
    self->n_active = PySequence_Size(active);
    if (self->n_bodies < 1 || self->n_joints < 0 || self->n_osc < 0 || self->n_active < 0) {
        if (!PyErr_Occurred()) PyErr_SetString(PyExc_ValueError, "a body needs >= 1 module");
        return -1;
    }
    if (root < 0 || root >= self->n_bodies) {
        PyErr_Format(PyExc_IndexError, "root %zd out of range", root);
        return -1;
    }
    Py_ssize_t nb = self->n_bodies, nj = self->n_joints, no = self->n_osc;
    ALLOC(bodies, void *, nb);
    ALLOC(angle, double, nb);
    ALLOC(parent, Py_ssize_t, nj);
    ALLOC(child, Py_ssize_t, nj);
    ALLOC(osc, Py_ssize_t, nj);
    ALLOC(ref, double, nj);
    ALLOC(motors, void *, nj);
    ALLOC(active, Py_ssize_t, self->n_active);
    ALLOC(amp, double, no);
    ALLOC(phase, double, no);
    ALLOC(freq, double, no);
    ALLOC(off, double, no);
    ALLOC(state, double, no);
    ALLOC(target, double, no);
    if (read_pointers(bodies, nb, self->bodies, "bodies") < 0) return -1;
    if (read_indices(parent, nj, self->parent, nb, "parent") < 0) return -1;
    if (read_indices(child, nj, self->child, nb, "child") < 0) return -1;
    if (read_indices(osc, nj, self->osc, no, "osc") < 0) return -1;
    if (read_doubles(ref, nj, self->ref, "ref") < 0) return -1;
    if (read_pointers(motors, nj, self->motors, "motors") < 0) return -1;
    if (read_indices(active, self->n_active, self->active, no, "active") < 0) return -1;
    PyObject *fast = PySequence_Fast(oscillators, "oscillators");
    if (!fast) return -1;
    for (Py_ssize_t i = 0; i < no; i++) {
        double p[4];
        if (read_doubles(PySequence_Fast_GET_ITEM(fast, i), 4, p,
                         "oscillator (amplitude, phase, frequency, offset)") < 0) {
            Py_DECREF(fast);
            return -1;
        }
        self->amp[i] = p[0];
        self->phase[i] = p[1];
        self->freq[i] = p[2];
        self->off[i] = p[3];
    }
    Py_DECREF(fast);
    if (ground != Py_None) { /* (xs, ys, k, nx, ny) of landing.Ground; shapes per body */
        PyObject *g = fast_of_length(ground, 5, "ground");
        if (!g) return -1;
        Py_ssize_t ng = PySequence_Size(PySequence_Fast_GET_ITEM(g, 0));
        if (ng < 2) {
            Py_DECREF(g);
            if (!PyErr_Occurred()) PyErr_SetString(PyExc_ValueError, "ground needs >= 2 points");
            return -1;
        }
        self->n_ground = ng;
        ALLOC(gx, double, ng);
        ALLOC(gy, double, ng);
        ALLOC(gk, double, ng - 1);
        ALLOC(gnx, double, ng - 1);
        ALLOC(gny, double, ng - 1);
        int rc = read_doubles(PySequence_Fast_GET_ITEM(g, 0), ng, self->gx, "ground xs");
        if (!rc) rc = read_doubles(PySequence_Fast_GET_ITEM(g, 1), ng, self->gy, "ground ys");
        if (!rc) rc = read_doubles(PySequence_Fast_GET_ITEM(g, 2), ng - 1, self->gk, "ground k");
        if (!rc) rc = read_doubles(PySequence_Fast_GET_ITEM(g, 3), ng - 1, self->gnx, "ground nx");
        if (!rc) rc = read_doubles(PySequence_Fast_GET_ITEM(g, 4), ng - 1, self->gny, "ground ny");
        Py_DECREF(g);
        if (rc) return -1;
        ALLOC(kind, int, nb);
        ALLOC(hx, double, nb);
        ALLOC(hy, double, nb);
        ALLOC(rad, double, nb);
        ALLOC(mass, double, nb);
        ALLOC(moment, double, nb);
        PyObject *sh = fast_of_length(shapes, nb, "shapes");
        if (!sh) return -1;
        for (Py_ssize_t b = 0; b < nb; b++) {
            double q[6];
            if (read_doubles(PySequence_Fast_GET_ITEM(sh, b), 6, q,
                             "shape (kind, hx, hy, rad, mass, moment)") < 0) {
                Py_DECREF(sh);
                return -1;
            }
            self->kind[b] = (int)q[0];
            self->hx[b] = q[1];
            self->hy[b] = q[2];
            self->rad[b] = q[3];
            self->mass[b] = q[4];
            self->moment[b] = q[5];
        }
        Py_DECREF(sh);
        self->mu = mu;
        self->slop = linear_slop;
        self->land_on = 1;
    }
    self->gain = gain;
    self->dt = dt;
    self->idt = 1.0 / dt;
    self->lim = lim;
    self->capw = (lim + slop) * self->idt;
    self->n_sub = substeps;
    self->h = dt / (double)substeps;
    self->base_iterations = iterations;
    self->root = root;
    reset_oscillators(self);
    Py_INCREF(keepalive);
    self->keepalive = keepalive;
    return 0;
}

static int check_ready(ServoLoop *self) {
    if (!self->keepalive) {
        PyErr_SetString(PyExc_RuntimeError, "ServoLoop not initialised");
        return -1;
    }
    return 0;
}

/* Advance every active oscillator once (the state is accumulated, as in the original). */
static void advance(ServoLoop *self) {
    for (Py_ssize_t k = 0; k < self->n_active; k++) {
        Py_ssize_t i = self->active[k];
        double s = self->state[i] + self->freq[i];
        self->state[i] = s;
        self->target[i] = self->amp[i] * sin(s + self->phase[i]) + self->off[i];
    }
}

/* The P-servo with Box2D's joint-limit behaviour (see env.py, "Joint limits"), for targets
 * indexed by osc[j]. */
static void drive(ServoLoop *self, const double *targets) {
    const double ahead = self->h, idt = self->idt, lim = self->lim, capw = self->capw;
    const double gain = self->gain;
    for (Py_ssize_t b = 0; b < self->n_bodies; b++) {
        void *h = self->bodies[b];
        self->angle[b] = self->get_angle(h) + self->get_avel(h) * ahead;
    }
    for (Py_ssize_t j = 0; j < self->n_joints; j++) {
        double a = self->angle[self->child[j]] - self->angle[self->parent[j]] - self->ref[j];
        double r = gain * (a - targets[self->osc[j]]);
        if (a >= lim) { /* at the upper limit: no further in, and back to within the slop */
            double f = a * idt - capw;
            if (f < 0.0) f = 0.0;
            if (r < f) r = f;
        } else if (a <= -lim) {
            double c = a * idt + capw;
            if (c > 0.0) c = 0.0;
            if (r > c) r = c;
        }
        self->set_rate(self->motors[j], r);
    }
}

static void timed_step(ServoLoop *self) {
    if (self->timing) {
        double t0 = now_seconds();
        self->step(self->space, self->h);
        self->step_seconds += now_seconds() - t0;
        self->step_calls++;
    } else {
        self->step(self->space, self->h);
    }
}

static void land_pass(ServoLoop *self);

/* One frame of physics: n_sub steps of h, each followed by the landing pass; -1 when a
 * collision callback raised */
static int physics_step(ServoLoop *self) {
    for (int s = 0; s < self->n_sub; s++) {
        timed_step(self);
        if (PyErr_Occurred()) return -1;
        if (self->n_sub > 1) self->set_iterations(self->space, self->base_iterations);
        land_pass(self);
    }
    return 0;
}

static double root_x(ServoLoop *self) {
    void *h = self->bodies[self->root];
    return self->get_pos(h).x + self->get_vel(h).x * self->h;
}

/* targets from a Python sequence into the oscillator target slots (closed loop: osc[j] = j) */
static int load_targets(ServoLoop *self, PyObject *seq) {
    return read_doubles(seq, self->n_osc, self->target, "targets");
}


/* ---- the landing (TOI) pass: a line-by-line mirror of landing.py, keep the two in step ---- */
#define BISECT_STEPS 24
#define SOLVE_STEPS 30
#define PUSH_STEPS 20

static Py_ssize_t ground_piece(ServoLoop *self, double x) {
    Py_ssize_t lo = 0, hi = self->n_ground; /* bisect_left */
    while (lo < hi) {
        Py_ssize_t mid = (lo + hi) / 2;
        if (self->gx[mid] < x)
            lo = mid + 1;
        else
            hi = mid;
    }
    Py_ssize_t i = lo - 1;
    if (i < 0) i = 0;
    if (i > self->n_ground - 2) i = self->n_ground - 2;
    return i;
}

static double vertex_overlap(ServoLoop *self, double px, double py, double rad, Py_ssize_t *piece) {
    if (px < self->gx[0] || px > self->gx[self->n_ground - 1]) {
        *piece = -1;
        return -1.0;
    }
    Py_ssize_t i = ground_piece(self, px);
    double yg = self->gy[i] + self->gk[i] * (px - self->gx[i]);
    *piece = i;
    return (yg - py) * self->gny[i] + rad;
}

static const double CORNER[4][2] = {{-1.0, -1.0}, {1.0, -1.0}, {1.0, 1.0}, {-1.0, 1.0}};

static double module_overlap(ServoLoop *self, Py_ssize_t b, double x, double y, double a,
                             Py_ssize_t *piece) {
    if (self->kind[b] == 1) return vertex_overlap(self, x, y, self->rad[b], piece);
    double c = cos(a), s = sin(a), best = -1.0;
    *piece = -1;
    for (int q = 0; q < 4; q++) {
        double lx = CORNER[q][0] < 0 ? -self->hx[b] : self->hx[b];
        double ly = CORNER[q][1] < 0 ? -self->hy[b] : self->hy[b];
        Py_ssize_t i;
        double d = vertex_overlap(self, x + c * lx - s * ly, y + s * lx + c * ly, self->rad[b],
                                  &i);
        if (d > best) {
            best = d;
            *piece = i;
        }
    }
    return best;
}

static void land_body(ServoLoop *self, Py_ssize_t b) {
    void *h = self->bodies[b];
    const double dt = self->h, slop = self->slop, target = 3.0 * slop, hx = self->hx[b];
    const double hy = self->hy[b], rad = self->rad[b];
    Vect p = self->get_pos(h), v = self->get_vel(h);
    double a = self->get_angle(h), w = self->get_avel(h);
    double x = p.x, y = p.y, vx = v.x, vy = v.y;
    double dx = vx * dt, dy = vy * dt, da = w * dt;
    Py_ssize_t piece;
    if (module_overlap(self, b, x + dx, y + dy, a + da, &piece) <= target) return;
    if (module_overlap(self, b, x, y, a, &piece) >= target) return;
    double lo = 0.0, hi = 1.0;
    for (int k = 0; k < BISECT_STEPS; k++) {
        double mid = 0.5 * (lo + hi);
        if (module_overlap(self, b, x + mid * dx, y + mid * dy, a + mid * da, &piece) > target)
            hi = mid;
        else
            lo = mid;
    }
    double xa = x + lo * dx, ya = y + lo * dy, aa = a + lo * da;
    for (int k = 0; k < PUSH_STEPS; k++) {
        double d = module_overlap(self, b, xa, ya, aa, &piece);
        if (d <= 1.5 * slop || piece < 0) break;
        double push = 0.75 * (d - slop);
        xa += push * self->gnx[piece];
        ya += push * self->gny[piece];
    }
    double cr[4][4] = {{0.0}}; /* rx, ry, nx, ny */
    int nc = 0;
    if (self->kind[b] == 1) {
        double d = vertex_overlap(self, xa, ya, rad, &piece);
        if (d > 0.0) {
            cr[0][0] = -self->gnx[piece] * hx;
            cr[0][1] = -self->gny[piece] * hx;
            cr[0][2] = self->gnx[piece];
            cr[0][3] = self->gny[piece];
            nc = 1;
        }
    } else {
        double c = cos(aa), s = sin(aa);
        for (int q = 0; q < 4; q++) {
            double lx = CORNER[q][0] < 0 ? -hx : hx;
            double ly = CORNER[q][1] < 0 ? -hy : hy;
            double px = xa + c * lx - s * ly;
            double py = ya + s * lx + c * ly;
            double d = vertex_overlap(self, px, py, rad, &piece);
            if (d > 0.0) {
                cr[nc][0] = px - xa;
                cr[nc][1] = py - ya;
                cr[nc][2] = self->gnx[piece];
                cr[nc][3] = self->gny[piece];
                nc++;
            }
        }
    }
    double im = 1.0 / self->mass[b], ii = 1.0 / self->moment[b], mu = self->mu;
    double jn[4] = {0.0, 0.0, 0.0, 0.0}, jt[4] = {0.0, 0.0, 0.0, 0.0}, rns[4];
    for (int j = 0; j < nc; j++) rns[j] = cr[j][0] * cr[j][3] - cr[j][1] * cr[j][2];
    int block = 0;
    double k11 = 0.0, k22 = 0.0, k12 = 0.0, det = 0.0;
    if (nc == 2) {
        k11 = im + ii * rns[0] * rns[0];
        k22 = im + ii * rns[1] * rns[1];
        k12 = im * (cr[0][2] * cr[1][2] + cr[0][3] * cr[1][3]) + ii * rns[0] * rns[1];
        det = k11 * k22 - k12 * k12;
        block = k11 * k11 < 1000.0 * det;
    }
    for (int k = 0; k < SOLVE_STEPS; k++) {
        for (int j = 0; j < nc; j++) {
            double rx = cr[j][0], ry = cr[j][1], nx = cr[j][2], ny = cr[j][3];
            double tx = ny, ty = -nx;
            double rt = rx * ty - ry * tx;
            double vt = (vx - w * ry) * tx + (vy + w * rx) * ty;
            double lam = -vt / (im + rt * rt * ii);
            double lim = mu * jn[j];
            double nw = jt[j] + lam;
            if (nw > lim)
                nw = lim;
            else if (nw < -lim)
                nw = -lim;
            lam = nw - jt[j];
            jt[j] = nw;
            vx += lam * tx * im;
            vy += lam * ty * im;
            w += lam * rt * ii;
        }
        if (block) {
            double r1x = cr[0][0], r1y = cr[0][1], n1x = cr[0][2], n1y = cr[0][3];
            double r2x = cr[1][0], r2y = cr[1][1], n2x = cr[1][2], n2y = cr[1][3];
            double a1 = jn[0], a2 = jn[1];
            double bx = (vx - w * r1y) * n1x + (vy + w * r1x) * n1y - (k11 * a1 + k12 * a2);
            double by = (vx - w * r2y) * n2x + (vy + w * r2x) * n2y - (k12 * a1 + k22 * a2);
            double x1 = -(k22 * bx - k12 * by) / det;
            double x2 = -(k11 * by - k12 * bx) / det;
            if (!(x1 >= 0.0 && x2 >= 0.0)) {
                x1 = -bx / k11;
                x2 = 0.0;
                if (!(x1 >= 0.0 && k12 * x1 + by >= 0.0)) {
                    x1 = 0.0;
                    x2 = -by / k22;
                    if (!(x2 >= 0.0 && k12 * x2 + bx >= 0.0)) {
                        x1 = 0.0;
                        x2 = 0.0;
                        if (!(bx >= 0.0 && by >= 0.0)) {
                            x1 = a1;
                            x2 = a2;
                        }
                    }
                }
            }
            double d1 = x1 - a1, d2 = x2 - a2;
            jn[0] = x1;
            jn[1] = x2;
            vx += (d1 * n1x + d2 * n2x) * im;
            vy += (d1 * n1y + d2 * n2y) * im;
            w += (d1 * rns[0] + d2 * rns[1]) * ii;
            continue;
        }
        for (int j = 0; j < nc; j++) {
            double rx = cr[j][0], ry = cr[j][1], nx = cr[j][2], ny = cr[j][3];
            double rn = rns[j];
            double vn = (vx - w * ry) * nx + (vy + w * rx) * ny;
            double lam = -vn / (im + rn * rn * ii);
            double nw = jn[j] + lam;
            if (nw < 0.0) nw = 0.0;
            lam = nw - jn[j];
            jn[j] = nw;
            vx += lam * nx * im;
            vy += lam * ny * im;
            w += lam * rn * ii;
        }
    }
    double rest = (1.0 - lo) * dt;
    Vect np = {xa + rest * vx - dt * vx, ya + rest * vy - dt * vy};
    Vect nv = {vx, vy};
    self->set_pos(h, np);
    self->set_angle(h, aa + rest * w - dt * w);
    self->set_vel(h, nv);
    self->set_avel(h, w);
    self->land_events++;
}

static void land_pass(ServoLoop *self) {
    if (!self->land_on) return;
    for (Py_ssize_t b = 0; b < self->n_bodies; b++) land_body(self, b);
}

static PyObject *servo_drive(ServoLoop *self, PyObject *Py_UNUSED(ignored)) {
    if (check_ready(self) < 0) return NULL;
    advance(self);
    drive(self, self->target);
    Py_RETURN_NONE;
}

static PyObject *servo_frame(ServoLoop *self, PyObject *Py_UNUSED(ignored)) {
    if (check_ready(self) < 0) return NULL;
    advance(self);
    drive(self, self->target);
    if (physics_step(self) < 0) return NULL; /* a collision callback may have failed */
    return PyFloat_FromDouble(root_x(self));
}

static PyObject *servo_drive_with(ServoLoop *self, PyObject *targets) {
    if (check_ready(self) < 0 || load_targets(self, targets) < 0) return NULL;
    drive(self, self->target);
    Py_RETURN_NONE;
}

static PyObject *servo_frame_with(ServoLoop *self, PyObject *targets) {
    if (check_ready(self) < 0 || load_targets(self, targets) < 0) return NULL;
    drive(self, self->target);
    if (physics_step(self) < 0) return NULL;
    return PyFloat_FromDouble(root_x(self));
}

static PyObject *servo_reset(ServoLoop *self, PyObject *Py_UNUSED(ignored)) {
    if (check_ready(self) < 0) return NULL;
    reset_oscillators(self);
    Py_RETURN_NONE;
}

static PyObject *servo_targets(ServoLoop *self, void *Py_UNUSED(closure)) {
    if (check_ready(self) < 0) return NULL;
    PyObject *out = PyList_New(self->n_osc);
    if (!out) return NULL;
    for (Py_ssize_t i = 0; i < self->n_osc; i++) {
        PyObject *v = PyFloat_FromDouble(self->target[i]);
        if (!v) {
            Py_DECREF(out);
            return NULL;
        }
        PyList_SET_ITEM(out, i, v);
    }
    return out;
}

/* frames(n, kill, boost): up to n open-loop frames; returns (xs, last) with xs the root x after
 * each frame (a list) and last the last of them above 0 (NaN when none was). It stops after a
 * frame whose x is not finite, or is below 0 when kill is set. After every frame an impact
 * boost that fired is restored, as env.step does. */
static PyObject *servo_frames(ServoLoop *self, PyObject *args) {
    Py_ssize_t n;
    int kill;
    PyObject *boost;
    if (check_ready(self) < 0) return NULL;
    if (!PyArg_ParseTuple(args, "npO", &n, &kill, &boost)) return NULL;
    if (n < 1) {
        PyErr_SetString(PyExc_ValueError, "frames: n must be >= 1");
        return NULL;
    }
    static PyObject *boosted = NULL, *restore = NULL;
    if (!boosted) boosted = PyUnicode_InternFromString("boosted");
    if (!restore) restore = PyUnicode_InternFromString("restore");
    if (!boosted || !restore) return NULL;
    PyObject *xs = PyList_New(0);
    if (!xs) return NULL;
    double last = NAN;
    for (Py_ssize_t i = 0; i < n; i++) {
        advance(self);
        drive(self, self->target);
        if (physics_step(self) < 0) goto fail;
        double x = root_x(self);
        PyObject *v = PyFloat_FromDouble(x);
        if (!v || PyList_Append(xs, v) < 0) {
            Py_XDECREF(v);
            goto fail;
        }
        Py_DECREF(v);
        if (x > 0.0) last = x;
        if (boost != Py_None) {
            PyObject *flag = PyObject_GetAttr(boost, boosted);
            if (!flag) goto fail;
            int on = PyObject_IsTrue(flag);
            Py_DECREF(flag);
            if (on < 0) goto fail;
            if (on) {
                PyObject *r = PyObject_CallMethodNoArgs(boost, restore);
                if (!r) goto fail;
                Py_DECREF(r);
            }
        }
        if (x - x != 0.0 || (kill && x < 0.0)) break;
    }
    return Py_BuildValue("(Nd)", xs, last);
fail:
    Py_DECREF(xs);
    return NULL;
}

static PyMethodDef servo_methods[] = {
    {"frames", (PyCFunction)servo_frames, METH_VARARGS,
     "frames(n, kill, boost): up to n open-loop frames: (root x after each, last one > 0)."},
    {"drive", (PyCFunction)servo_drive, METH_NOARGS,
     "Advance the oscillators and set every motor rate (no physics step)."},
    {"frame", (PyCFunction)servo_frame, METH_NOARGS,
     "drive(), one cpSpaceStep, and the root's look-ahead x."},
    {"drive_with", (PyCFunction)servo_drive_with, METH_O,
     "Set every motor rate for the given joint targets (closed loop; no physics step)."},
    {"frame_with", (PyCFunction)servo_frame_with, METH_O,
     "drive_with(targets), one cpSpaceStep, and the root's look-ahead x."},
    {"reset", (PyCFunction)servo_reset, METH_NOARGS, "Restart every oscillator at phase 0."},
    {NULL, NULL, 0, NULL},
};

static PyGetSetDef servo_getset[] = {
    {"targets", (getter)servo_targets, NULL, "The current joint targets, by oscillator.", NULL},
    {NULL, NULL, NULL, NULL, NULL},
};

static PyMemberDef servo_members[] = {
    {"land_events", T_LONGLONG, offsetof(ServoLoop, land_events), 0,
     "Modules put back to their time of impact so far (the landing pass)."},
    {"timing", T_INT, offsetof(ServoLoop, timing), 0,
     "Nonzero: time every physics step into step_seconds / step_calls (benchmarks)."},
    {"step_seconds", T_DOUBLE, offsetof(ServoLoop, step_seconds), 0,
     "Seconds spent inside cpSpaceStep while timing."},
    {"step_calls", T_LONGLONG, offsetof(ServoLoop, step_calls), 0,
     "Physics steps timed so far."},
    {NULL, 0, 0, 0, NULL},
};

static PyTypeObject ServoLoopType = {
    PyVarObject_HEAD_INIT(NULL, 0).tp_name = "gesp_evo.environments.modular2d._servo.ServoLoop",
    .tp_doc = "Oscillators, P-servo and physics step of one built creature, in C.",
    .tp_basicsize = sizeof(ServoLoop),
    .tp_flags = Py_TPFLAGS_DEFAULT,
    .tp_new = PyType_GenericNew,
    .tp_init = (initproc)servo_init,
    .tp_dealloc = (destructor)servo_dealloc,
    .tp_methods = servo_methods,
    .tp_getset = servo_getset,
    .tp_members = servo_members,
};

static struct PyModuleDef servo_module = {
    PyModuleDef_HEAD_INIT,
    .m_name = "_servo",
    .m_doc = "The compiled per-frame servo loop of the 2D world (see env.py).",
    .m_size = -1,
};

PyMODINIT_FUNC PyInit__servo(void) {
    if (PyType_Ready(&ServoLoopType) < 0) return NULL;
    PyObject *m = PyModule_Create(&servo_module);
    if (!m) return NULL;
    Py_INCREF(&ServoLoopType);
    if (PyModule_AddObject(m, "ServoLoop", (PyObject *)&ServoLoopType) < 0) {
        Py_DECREF(&ServoLoopType);
        Py_DECREF(m);
        return NULL;
    }
    return m;
}

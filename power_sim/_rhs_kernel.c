/* Compiled residual f(z) of power_sim's DAE, the same arithmetic as the numpy path of
 * DaeModel.rhs_fast (power_sim/model.py), one scenario at a time.
 *
 * Why it exists: at a batch of one, rhs_fast's ~40 numpy calls per evaluation cost about
 * 25 us, while the arithmetic is about 600 flops. The integrator evaluates f three to
 * four times per step, so this is most of a single scenario's wall time.
 *
 * What it knows of the model: only the feature formation of DaeModel._machine_rows
 * (trigonometry of the rotor angles, the stator currents, |V|, the governor clamp, the
 * AVR input, the loads' currents). Every linear map (stator admittance, machine rows,
 * network) comes from Python as a sparse matrix in compressed columns, built from the
 * very matrices the numpy path multiplies by, so the case data has one source.
 *
 * Every scenario is computed by the same code from its own row, so a scenario gives the
 * same bits alone or in a batch. Non-finite inputs propagate (max/min below keep NaN as
 * numpy does), so the integrator's non-finite check still sees them.
 *
 * Interface (see power_sim/kernel.py, the only caller):
 *   prepare(dims, idx, pmax, v2min, ws_ptr, ws_row, ws_val, wm_..., wn_...) -> capsule
 *   rhs(capsule, z, coef, pq4, out)   out is (B, n) for f, or (B, n_x) for the machine rows
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

typedef struct {
    Py_ssize_t ncol;
    int *ptr;     /* ncol + 1 */
    int *row;
    double *val;  /* y[j] = sum_k x[row[k]] val[k], k in ptr[j] .. ptr[j+1] */
} csc_t;

/* dims, in this order (kernel.py builds them) */
enum { D_M, D_G, D_N, D_NX, D_NL, D_HAS_T2, D_DELTA, D_OMEGA, D_ED, D_VC, D_VF, D_U0,
       D_COUNT };

typedef struct {
    int M, G, N, nx, n, nl, has_t2;
    int i_delta, i_omega, i_ed, i_vc, i_vf, i_u0;  /* slice starts in z (Eq follows Ed) */
    int *idx;         /* mre, mim (M each: z index of Re V, Im V at the machine buses), lre, lim
                         (nl each: the same at the load buses), gsel (G: machine position of
                         each governor), wg (G: omega row of each governed machine in f) */
    int *mre, *mim, *lre, *lim, *gsel, *wg;  /* views into idx */
    double *pmax;     /* G */
    double v2min;
    int lf, lx;       /* lengths of the machine and network feature vectors */
    csc_t ws, wm, wn;
} kernel_t;

static inline double max_nan(double a, double b) { return (a >= b || a != a) ? a : b; }
static inline double min_nan(double a, double b) { return (a <= b || a != a) ? a : b; }

static void csc_apply(const csc_t *w, const double *x, double *y)
{
    for (Py_ssize_t j = 0; j < w->ncol; j++) {
        double acc = 0.0;
        for (int k = w->ptr[j]; k < w->ptr[j + 1]; k++)
            acc += x[w->row[k]] * w->val[k];
        y[j] = acc;
    }
}

static void kernel_free(PyObject *capsule)
{
    kernel_t *k = (kernel_t *)PyCapsule_GetPointer(capsule, "power_sim.rhs_kernel");
    if (k) {
        csc_t *w[3] = {&k->ws, &k->wm, &k->wn};
        for (int m = 0; m < 3; m++) {
            free(w[m]->ptr);
            free(w[m]->row);
            free(w[m]->val);
        }
        free(k->idx);
        free(k->pmax);
        free(k);
    }
}

/* one scenario: f (or its machine rows) of z */
static void rhs_one(const kernel_t *k, const double *z, const double *coef,
                    const double *pq4, double *out, int full, double *work)
{
    const int M = k->M, G = k->G, nx = k->nx, nl = k->nl, N = k->N;
    const double *Pmc = coef, *ka = coef + M, *VREF = coef + 2 * M, *lim0 = coef + 3 * M;
    const double *Rinv = coef + 4 * M, *k2 = coef + 4 * M + G, *Pm0 = coef + 4 * M + 2 * G;
    double *sn = work, *cs = sn + M;          /* sin, cos of delta */
    double *xs = cs + M;                      /* [E'd, E'q, a s, a c, b s, b c]: 6M */
    double *idq = xs + 6 * M;                 /* [Id, Iq]: 2M */
    double *F = idq + 2 * M;                  /* machine features: lf */
    double *X = F + k->lf;                    /* network features: lx */
    for (int i = 0; i < M; i++) {
        double d = z[k->i_delta + i];
        sn[i] = sin(d);
        cs[i] = cos(d);
        double a = z[k->mre[i]], b = z[k->mim[i]];
        xs[i] = z[k->i_ed + i];
        xs[M + i] = z[k->i_ed + M + i];
        xs[2 * M + i] = a * sn[i];
        xs[3 * M + i] = a * cs[i];
        xs[4 * M + i] = b * sn[i];
        xs[5 * M + i] = b * cs[i];
    }
    csc_apply(&k->ws, xs, idq);  /* eq. (17) */
    /* F = [x, omega - 1, E'd Id, E'q Iq, Id, Iq, Vt, u1, KA (VREF - VC - Vf), (omega - 1)/R,
     * Pmc] (DaeModel._machine_rows) */
    double *p = F;
    memcpy(p, z, (size_t)nx * sizeof(double));
    p += nx;
    for (int i = 0; i < M; i++) p[i] = z[k->i_omega + i] - 1.0;
    p += M;
    for (int i = 0; i < 2 * M; i++) p[i] = xs[i] * idq[i];
    p += 2 * M;
    memcpy(p, idq, (size_t)(2 * M) * sizeof(double));
    p += 2 * M;
    for (int i = 0; i < M; i++) p[i] = hypot(z[k->mre[i]], z[k->mim[i]]);
    p += M;
    for (int j = 0; j < G; j++)
        p[j] = min_nan(max_nan(Pm0[j] - z[k->i_u0 + j], 0.0), k->pmax[j]);
    p += G;
    for (int i = 0; i < M; i++)
        p[i] = ka[i] * (VREF[i] - z[k->i_vc + i] - z[k->i_vf + i]) + lim0[i];
    p += M;
    for (int j = 0; j < G; j++) p[j] = Rinv[j] * (z[k->i_omega + k->gsel[j]] - 1.0);
    p += G;
    memcpy(p, Pmc, (size_t)M * sizeof(double));
    csc_apply(&k->wm, F, out);
    if (k->has_t2)  /* governor T2 term: 1/R T2/(2H) f_omega */
        for (int j = 0; j < G; j++) out[k->i_u0 + j] += k2[j] * out[k->wg[j]];
    if (!full)
        return;
    /* X = [V, terminal current [Id s, Id c, Iq s, Iq c], load current [P a, Q b, -Q a, P b]
     * / max(|V|^2, vmin^2)] (DaeModel.rhs_fast) */
    memcpy(X, z + nx, (size_t)(2 * N) * sizeof(double));
    double *q = X + 2 * N;
    for (int i = 0; i < M; i++) {
        q[i] = idq[i] * sn[i];
        q[M + i] = idq[i] * cs[i];
        q[2 * M + i] = idq[M + i] * sn[i];
        q[3 * M + i] = idq[M + i] * cs[i];
    }
    q += 4 * M;
    for (int l = 0; l < nl; l++) {
        double a = z[k->lre[l]], b = z[k->lim[l]];
        double m2 = max_nan(a * a + b * b, k->v2min);
        double ua = a / m2, ub = b / m2;
        q[l] = pq4[l] * ua;
        q[nl + l] = pq4[nl + l] * ub;
        q[2 * nl + l] = pq4[2 * nl + l] * ua;
        q[3 * nl + l] = pq4[3 * nl + l] * ub;
    }
    csc_apply(&k->wn, X, out + nx);
}

/* ----- argument handling ----------------------------------------------------------- */
static int get_buf(PyObject *obj, Py_buffer *view, char kind, int writable, const char *name)
{
    int flags = PyBUF_C_CONTIGUOUS | PyBUF_FORMAT | (writable ? PyBUF_WRITABLE : 0);
    const char *what = kind == 'd' ? "float64" : "int32";
    if (PyObject_GetBuffer(obj, view, flags) < 0) {
        PyErr_Format(PyExc_TypeError, "rhs kernel: %s must be a C-contiguous%s %s array", name,
                     writable ? " writable" : "", what);
        return -1;
    }
    const char *f = view->format;
    if (f[0] == '=' || f[0] == '<' || f[0] == '@')
        f++;
    if (f[0] != kind || f[1] != '\0' || view->itemsize != (kind == 'd' ? 8 : 4)) {
        PyErr_Format(PyExc_TypeError, "rhs kernel: %s has item format '%s', expected %s", name,
                     view->format, what);
        PyBuffer_Release(view);
        return -1;
    }
    return 0;
}

/* a private copy of a buffer of `count` items (count < 0: any length, stored in *count_out) */
static void *take(PyObject *obj, char kind, Py_ssize_t count, Py_ssize_t *count_out,
                  const char *name)
{
    Py_buffer v;
    if (get_buf(obj, &v, kind, 0, name) < 0)
        return NULL;
    Py_ssize_t got = v.len / v.itemsize;
    if (count >= 0 && got != count) {
        PyErr_Format(PyExc_ValueError, "rhs kernel: %s has %zd items, expected %zd", name, got,
                     count);
        PyBuffer_Release(&v);
        return NULL;
    }
    void *dst = malloc(v.len > 0 ? (size_t)v.len : 1);
    if (!dst)
        PyErr_NoMemory();
    else
        memcpy(dst, v.buf, (size_t)v.len);
    if (count_out)
        *count_out = got;
    PyBuffer_Release(&v);
    return dst;
}

/* a CSC matrix with nrow rows and ncol columns, its structure checked */
static int take_csc(csc_t *w, PyObject *ptr, PyObject *row, PyObject *val, int nrow, int ncol,
                    const char *name)
{
    Py_ssize_t nnz = 0, nrow_idx = 0;
    w->ncol = ncol;
    if (!(w->ptr = (int *)take(ptr, 'i', ncol + 1, NULL, name))
        || !(w->row = (int *)take(row, 'i', -1, &nrow_idx, name))
        || !(w->val = (double *)take(val, 'd', -1, &nnz, name)))
        return -1;
    if (nrow_idx != nnz || w->ptr[0] != 0 || w->ptr[ncol] != nnz) {
        PyErr_Format(PyExc_ValueError, "rhs kernel: %s is not a consistent CSC matrix", name);
        return -1;
    }
    for (int j = 0; j < ncol; j++)
        if (w->ptr[j + 1] < w->ptr[j]) {
            PyErr_Format(PyExc_ValueError, "rhs kernel: %s column pointers decrease", name);
            return -1;
        }
    for (Py_ssize_t i = 0; i < nnz; i++)
        if (w->row[i] < 0 || w->row[i] >= nrow) {
            PyErr_Format(PyExc_ValueError, "rhs kernel: %s row index %d outside [0, %d)", name,
                         w->row[i], nrow);
            return -1;
        }
    return 0;
}

static PyObject *prepare(PyObject *self, PyObject *args)
{
    (void)self;
    PyObject *odims, *oidx, *opmax, *o[9];
    double v2min;
    if (!PyArg_ParseTuple(args, "OOOdOOOOOOOOO:prepare", &odims, &oidx, &opmax, &v2min, &o[0],
                          &o[1], &o[2], &o[3], &o[4], &o[5], &o[6], &o[7], &o[8]))
        return NULL;
    kernel_t *k = (kernel_t *)calloc(1, sizeof(kernel_t));
    if (!k)
        return PyErr_NoMemory();
    PyObject *cap = PyCapsule_New(k, "power_sim.rhs_kernel", kernel_free);
    if (!cap) {
        free(k);
        return NULL;
    }
    /* from here on the capsule owns k: every exit frees it through kernel_free */
    int *dims = (int *)take(odims, 'i', D_COUNT, NULL, "dims");
    if (!dims)
        goto fail;
    k->M = dims[D_M]; k->G = dims[D_G]; k->N = dims[D_N]; k->nx = dims[D_NX];
    k->nl = dims[D_NL]; k->has_t2 = dims[D_HAS_T2];
    k->i_delta = dims[D_DELTA]; k->i_omega = dims[D_OMEGA]; k->i_ed = dims[D_ED];
    k->i_vc = dims[D_VC]; k->i_vf = dims[D_VF]; k->i_u0 = dims[D_U0];
    free(dims);
    const int M = k->M, G = k->G, nl = k->nl;
    k->n = k->nx + 2 * k->N;
    k->lf = k->nx + 8 * M + 2 * G;
    k->lx = 2 * k->N + 4 * M + 4 * nl;
    const int nidx = 2 * M + 2 * nl + 2 * G;
    if (!(k->idx = (int *)take(oidx, 'i', nidx, NULL, "idx"))
        || !(k->pmax = (double *)take(opmax, 'd', G, NULL, "pmax")))
        goto fail;
    for (int i = 0; i < nidx; i++)
        if (k->idx[i] < 0 || k->idx[i] >= k->n) {
            PyErr_Format(PyExc_ValueError, "rhs kernel: index %d outside [0, %d)", k->idx[i],
                         k->n);
            goto fail;
        }
    k->mre = k->idx; k->mim = k->idx + M; k->lre = k->idx + 2 * M;
    k->lim = k->idx + 2 * M + nl; k->gsel = k->idx + 2 * M + 2 * nl;
    k->wg = k->gsel + G;
    k->v2min = v2min;
    if (take_csc(&k->ws, o[0], o[1], o[2], 6 * M, 2 * M, "stator matrix") < 0
        || take_csc(&k->wm, o[3], o[4], o[5], k->lf, k->nx, "machine matrix") < 0
        || take_csc(&k->wn, o[6], o[7], o[8], k->lx, 2 * k->N, "network matrix") < 0)
        goto fail;
    return cap;
fail:
    Py_DECREF(cap);
    return NULL;
}

static PyObject *rhs(PyObject *self, PyObject *args)
{
    (void)self;
    PyObject *cap, *oz, *oc, *op, *oo;
    if (!PyArg_ParseTuple(args, "OOOOO:rhs", &cap, &oz, &oc, &op, &oo))
        return NULL;
    kernel_t *k = (kernel_t *)PyCapsule_GetPointer(cap, "power_sim.rhs_kernel");
    if (!k)
        return NULL;
    /* pq4 may be None for the machine rows alone (they do not involve the demand) */
    Py_buffer z, c, p = {0}, o;
    const int have_p = op != Py_None;
    if (get_buf(oz, &z, 'd', 0, "z") < 0)
        return NULL;
    if (get_buf(oc, &c, 'd', 0, "coef") < 0) {
        PyBuffer_Release(&z);
        return NULL;
    }
    if (have_p && get_buf(op, &p, 'd', 0, "pq4") < 0) {
        PyBuffer_Release(&z);
        PyBuffer_Release(&c);
        return NULL;
    }
    if (get_buf(oo, &o, 'd', 1, "out") < 0) {
        PyBuffer_Release(&z);
        PyBuffer_Release(&c);
        if (have_p)
            PyBuffer_Release(&p);
        return NULL;
    }
    const Py_ssize_t d = (Py_ssize_t)sizeof(double);
    const Py_ssize_t n = k->n, nc = 4 * k->M + 3 * k->G, np4 = 4 * k->nl;
    const Py_ssize_t B = z.len / (n * d);
    const int full = o.len == B * n * d;
    PyObject *ret = NULL;
    if (z.len != B * n * d || c.len != B * nc * d || (full && !have_p)
        || (have_p && p.len != B * np4 * d) || !(full || o.len == B * k->nx * d)) {
        PyErr_Format(PyExc_ValueError, "rhs kernel: shapes do not agree (z %zd, coef %zd, "
                     "pq4 %zd, out %zd doubles for n = %zd, n_x = %d)", z.len / d, c.len / d,
                     have_p ? p.len / d : (Py_ssize_t)-1, o.len / d, n, k->nx);
        goto done;
    }
    {
        const Py_ssize_t nout = full ? n : k->nx;
        const size_t nwork = (size_t)(10 * k->M + k->lf + k->lx);
        double *work = (double *)malloc(nwork * sizeof(double));
        if (!work) {
            PyErr_NoMemory();
            goto done;
        }
        const double *zb = (const double *)z.buf, *cb = (const double *)c.buf;
        const double *pb = have_p ? (const double *)p.buf : NULL;
        double *ob = (double *)o.buf;
        Py_BEGIN_ALLOW_THREADS
        for (Py_ssize_t s = 0; s < B; s++)
            rhs_one(k, zb + s * n, cb + s * nc, pb ? pb + s * np4 : NULL, ob + s * nout, full,
                    work);
        Py_END_ALLOW_THREADS
        free(work);
        ret = Py_None;
        Py_INCREF(ret);
    }
done:
    PyBuffer_Release(&z);
    PyBuffer_Release(&c);
    if (have_p)
        PyBuffer_Release(&p);
    PyBuffer_Release(&o);
    return ret;
}

static PyMethodDef methods[] = {
    {"prepare", prepare, METH_VARARGS, "prepare(...) -> capsule (see power_sim/kernel.py)"},
    {"rhs", rhs, METH_VARARGS, "rhs(kernel, z, coef, pq4, out): f(z) into out"},
    {NULL, NULL, 0, NULL}};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_rhs_kernel",
                                    "Compiled DAE residual of power_sim (see kernel.py).", -1,
                                    methods, NULL, NULL, NULL, NULL};

PyMODINIT_FUNC PyInit__rhs_kernel(void) { return PyModule_Create(&module); }

/* The feature-level closed loop (experiment.loop._iterate on projected dots), iteration after
 * iteration in one call: the world measures (its latency interpolated, the dots seen and what the
 * tracker adds to them), the servo steps (the warm pose, the inverse geometric model, the position
 * law (5) with the final-pose filter, eq. (9), the head's rates (32)-(34), the stopping rule), the
 * plant applies. The law is the paper's position-based one, or IBVS or 2½-D (control.ibvs,
 * control.hybrid). Every piece is the kernel the per-run loop calls; the per-run loop (Python over
 * the same kernels) is the reference, and the parity tests hold the two together.
 *
 * What this loop does not do it hands back (LOOP_PYTHON) before changing anything of that
 * iteration — a warm pose to start again from scratch, an inverse model that needs its restarts or
 * its search about a singularity, an unreachable pose, the head's least squares, a failed solve —
 * and the caller runs the whole run through the per-run loop, which is exact by definition.
 *
 * The arguments are flat float64 arrays read in order (experiment/compiled_loop.py writes them in
 * the same order): `p` the run's constants, `state` what changes, `draws` and `arm_draws` the two
 * generators' standard normals in the order the per-run loop draws them, `log` each iteration's true
 * q, head angles and target pose. */
#include "kernels.h"

#include <math.h>
#include <string.h>

enum { LOOP_DONE = 0, LOOP_PYTHON = 1, LOOP_DRAWS = 2 };
enum { LOOP_CONVERGED = 0, LOOP_MAX_ITERATIONS = 1, LOOP_TARGET_LOST = 2, LOOP_DIVERGED = 3, LOOP_JOINT_LIMIT = 4 };
enum { IK_CHAIN = 0, IK_GANTRY6 = 1, IK_ROV_ARM6 = 2 };
enum { NOISE_NONE = 0, NOISE_GAUSSIAN = 1, NOISE_MODEL = 2 };
enum { LAW_PBVS = 0, LAW_IBVS = 1, LAW_HYBRID = 2 };
enum { DEPTH_CURRENT = 0, DEPTH_DESIRED = 1, DEPTH_MEAN = 2 }; /* control.ibvs.Depth */
enum { LOOP_MAX_DOTS = 256, LOOP_MAX_Q = 16, LOOP_MAX_WINDOW = 256, LOOP_MAX_STATES = 64 };

static const double DIVERGED_MM = 5e3, SLOW = 3.0, WELL_CONDITIONED = 1e-4, CROWDED = 1e-2;

typedef struct { /* a head: pt_M_c(pan, tilt) = R(pan_axis, a) pan_M_tilt R(tilt_axis, b) tilt_M_c */
    const double *pan_axis, *pan_M_tilt, *tilt_axis, *tilt_M_c, *offset, *scale;
} Head;

typedef struct {
    double dt, latency, noise_px, shape_px, shape_rad, margin, min_cos;
    long max_iterations, nq, n_true, n_believed, dots, noise_mode, delay, ik_mode, has_q0, goals;
    const double *true_cam, *size, *true_pt_M_m, *true_e_M_o, *believed_cam, *m_M_pt, *o_M_e, *e_T_o;
    Head true_head, believed_head;
    double dead_band, saturation, alpha, arm_noise, head_limit, rate_limit;
    double at_zero, at_infinity, slope, pan_gain, pan_mu, translation_mm, rotation_deg;
    long window, filter_frames, pantilt_control;
    double rank_tol, restart_rms, ik_tol;
    long ik_iterations, law, depth, has_learnt; /* has_learnt: an image to reach, its dots learnt */
    const double *lower, *upper, *gains;                                       /* the true arm */
    const double *b_lower, *b_upper, *search_lower, *search_upper, *turn, *continuous, *middle, *q0;
    const double *xyz, *normal, *discs, *b_xyz, *o_P_r, *goal, *noise, *true_chain, *believed_chain;
    const double *pt_M_ci, *ci_goal, *learnt; /* the plan's head pose and goals in F_ci; the learnt dots (flag, F_ci) */
} Run;

typedef struct {
    double *q, *applied, *queue, *head, *states, *dot_state, *shape, *cursor, *c_M_o, *q_hat, *has_q_hat, *goal;
    double *recent, *poses, *total, *unreachable, *status, *k, *t;
} State;

static const double *next_field(const double **at, long n)
{
    const double *p = *at;
    *at += n;
    return p;
}

static void read_head(const double **at, Head *h)
{
    h->pan_axis = next_field(at, 3), h->pan_M_tilt = next_field(at, 16), h->tilt_axis = next_field(at, 3), h->tilt_M_c = next_field(at, 16);
    h->offset = next_field(at, 2), h->scale = next_field(at, 2);
}

/* the constants, in experiment/compiled_loop.py's order; 0 when they do not fit p's n doubles */
static int read_run(const double *p, Py_ssize_t n, Run *r)
{
    const double *at = p, *end = p + n;
    r->dt = *at++, r->max_iterations = (long)*at++, r->latency = *at++;
    r->nq = (long)*at++, r->n_true = (long)*at++, r->n_believed = (long)*at++, r->dots = (long)*at++;
    r->noise_px = *at++, r->noise_mode = (long)*at++, r->shape_px = *at++, r->shape_rad = *at++;
    r->margin = *at++, r->min_cos = *at++;
    r->true_cam = next_field(&at, CAMERA_SIZE), r->size = next_field(&at, 2), r->true_pt_M_m = next_field(&at, 16);
    r->true_e_M_o = next_field(&at, 16);
    read_head(&at, &r->true_head);
    r->believed_cam = next_field(&at, CAMERA_SIZE);
    read_head(&at, &r->believed_head);
    r->m_M_pt = next_field(&at, 16), r->o_M_e = next_field(&at, 16), r->e_T_o = next_field(&at, 3);
    r->dead_band = *at++, r->saturation = *at++, r->alpha = *at++, r->arm_noise = *at++, r->delay = (long)*at++;
    r->head_limit = *at++, r->rate_limit = *at++;
    r->at_zero = *at++, r->at_infinity = *at++, r->slope = *at++, r->pan_gain = *at++, r->pan_mu = *at++;
    r->translation_mm = *at++, r->rotation_deg = *at++, r->window = (long)*at++, r->filter_frames = (long)*at++;
    r->pantilt_control = (long)*at++, r->ik_mode = (long)*at++, r->has_q0 = (long)*at++, r->goals = (long)*at++;
    r->rank_tol = *at++, r->restart_rms = *at++, r->ik_tol = *at++, r->ik_iterations = (long)*at++;
    r->law = (long)*at++, r->depth = (long)*at++;
    long nq = r->nq, dots = r->dots;
    if (at > end || nq < 1 || nq > LOOP_MAX_Q || dots < 1 || dots > LOOP_MAX_DOTS || r->window < 1 ||
        r->window > LOOP_MAX_WINDOW || r->filter_frames < 1 || r->filter_frames > LOOP_MAX_WINDOW || r->goals < 0 ||
        r->law < LAW_PBVS || r->law > LAW_HYBRID || r->depth < DEPTH_CURRENT || r->depth > DEPTH_MEAN)
        return 0;
    r->lower = next_field(&at, nq), r->upper = next_field(&at, nq), r->gains = next_field(&at, nq);
    r->b_lower = next_field(&at, nq), r->b_upper = next_field(&at, nq), r->search_lower = next_field(&at, nq);
    r->search_upper = next_field(&at, nq), r->turn = next_field(&at, nq), r->continuous = next_field(&at, nq);
    r->middle = next_field(&at, nq), r->q0 = next_field(&at, nq);
    r->xyz = next_field(&at, 3 * dots), r->normal = next_field(&at, 3 * dots), r->discs = next_field(&at, 7 * dots);
    r->b_xyz = next_field(&at, 3 * dots), r->o_P_r = next_field(&at, 3), r->noise = next_field(&at, NOISE_SIZE);
    r->true_chain = next_field(&at, 16 + CHAIN_JOINT * r->n_true);
    r->believed_chain = next_field(&at, 16 + CHAIN_JOINT * r->n_believed);
    r->goal = next_field(&at, 16 * r->goals);
    r->pt_M_ci = next_field(&at, 16), r->ci_goal = next_field(&at, 16 * r->goals), r->learnt = next_field(&at, 4 * dots);
    if (at != end || r->n_true > CHAIN_MAX || r->n_believed > CHAIN_MAX)
        return 0;
    r->has_learnt = 0;
    for (long k = 0; k < dots; k++)
        r->has_learnt = r->has_learnt || r->learnt[4 * k] != 0.0;
    return 1;
}

static long states_capacity(const Run *r) { return (long)ceil(r->latency / r->dt) + 3; }

/* the state, in experiment/compiled_loop.py's order; 0 when it does not fit */
static int read_state(double *s, Py_ssize_t n, const Run *r, State *st)
{
    double *at = s, *end = s + n;
    long nq = r->nq;
    st->q = at, at += nq, st->applied = at, at += nq, st->queue = at, at += 1 + r->delay * nq;
    st->head = at, at += 2, st->states = at, at += 2 + states_capacity(r) * (3 + nq);
    st->dot_state = at, at += STATE_COLUMNS * r->dots, st->shape = at, at += SHAPE_SIZE, st->cursor = at, at += 2;
    st->c_M_o = at, at += 16, st->q_hat = at, at += nq, st->has_q_hat = at++, st->goal = at++;
    st->recent = at, at += 1 + 2 * r->window, st->poses = at, at += 1 + 16 * r->filter_frames;
    st->total = at, at += 2, st->unreachable = at++, st->status = at++, st->k = at++, st->t = at++;
    return at == end && states_capacity(r) <= LOOP_MAX_STATES;
}

static void head_pose(const Head *h, double pan, double tilt, double *M)
{
    double a = h->scale[0] * pan + h->offset[0], b = h->scale[1] * tilt + h->offset[1];
    pantilt_core(h->pan_axis, a, h->pan_M_tilt, h->tilt_axis, b, h->tilt_M_c, M);
}

/* the dots' centre of gravity, in pixels */
static void centre_of(const double *uv, Py_ssize_t n, double centre[2])
{
    centre[0] = centre[1] = 0.0;
    for (Py_ssize_t i = 0; i < n; i++)
        centre[0] += uv[2 * i], centre[1] += uv[2 * i + 1];
    centre[0] /= (double)n, centre[1] /= (double)n;
}

/* Servo.head_rates: the rates that centre `centre` (pixels) through the believed head at pt_M_cc
 * (its pan reading `pan`), the law's sum `total` advanced, eqs. (32)-(34); 0 when the head's least
 * squares are needed */
static int head_rates_of(const Run *r, const double centre[2], const double *pt_M_cc, double pan, double mu,
                         double total[2], double rates[2])
{
    const Head *h = &r->believed_head;
    double X[2], work[8];
    normalize_core(centre, 1, r->believed_cam, 20, X, work);
    double d = 1.0 + X[0] * X[0] + X[1] * X[1], err[2] = {X[1] / d, -X[0] / d}, omega[2];
    total[0] += err[0], total[1] += err[1];
    omega[0] = -r->pan_gain * err[0] - mu * total[0];
    omega[1] = -r->pan_gain * err[1] - mu * total[1];
    double a = h->scale[0] * pan + h->offset[0];
    return head_rates_core(omega, pt_M_cc, a, h->pan_axis, h->pan_M_tilt, h->tilt_axis, h->scale[0], h->scale[1], rates);
}

/* cc_M_oc = pt_M_c(pan, tilt)⁻¹ pt_M_m m_M_e e_M_o, the truth */
static void true_c_M_o(const Run *r, const double *m_M_e, double pan, double tilt, double *out)
{
    double pt_M_c[16], c_M_pt[16], a[16], b[16];
    head_pose(&r->true_head, pan, tilt, pt_M_c);
    rigid_inverse(pt_M_c, c_M_pt);
    matmul4(c_M_pt, r->true_pt_M_m, a);
    matmul4(a, m_M_e, b);
    matmul4(b, r->true_e_M_o, out);
}

typedef struct {
    double t, pan, tilt, uv[2 * LOOP_MAX_DOTS];
    Py_ssize_t rows[LOOP_MAX_DOTS], n;
} Seen;

/* World.measure(t): the state at t − latency, the dots seen through the truth and what the tracker
 * adds to them (draws consumed from `draws`); LOOP_DRAWS when too few are left */
static int measure(const Run *r, State *st, double t, const double *draws, Py_ssize_t n_draws, double *frames,
                   Seen *m)
{
    long nq = r->nq, cap = states_capacity(r), width = 3 + nq;
    double *ring = st->states + 2, *start = st->states, *count = st->states + 1;
    if ((long)*count == cap)
        return LOOP_PYTHON;
    double *slot = ring + width * (((long)*start + (long)*count) % cap);
    slot[0] = t, memcpy(slot + 1, st->q, nq * sizeof(double)), slot[1 + nq] = st->head[0], slot[2 + nq] = st->head[1];
    *count += 1;
#define STATE(i) (ring + width * (((long)*start + (i)) % cap))
    double at = t - r->latency > STATE(0)[0] ? t - r->latency : STATE(0)[0];
    while (*count > 1 && STATE(1)[0] <= at)
        *start = (double)(((long)*start + 1) % cap), *count -= 1;
    double q[LOOP_MAX_Q], pan = st->head[0], tilt = st->head[1];
    memcpy(q, st->q, nq * sizeof(double));
    if (*count > 1 && at > STATE(0)[0]) {
        const double *s0 = STATE(0), *s1 = STATE(1);
        double w = (at - s0[0]) / (s1[0] - s0[0]);
        for (long j = 0; j < nq; j++)
            q[j] = s0[1 + j] + w * (s1[1 + j] - s0[1 + j]);
        pan = s0[1 + nq] + w * (s1[1 + nq] - s0[1 + nq]), tilt = s0[2 + nq] + w * (s1[2 + nq] - s0[2 + nq]);
    } else if (at < t) {
        const double *s0 = STATE(0);
        memcpy(q, s0 + 1, nq * sizeof(double));
        pan = s0[1 + nq], tilt = s0[2 + nq];
    }
#undef STATE
    double m_M_e[16], c_M_o[16];
    chain_frames_core(r->true_chain, r->n_true, q, frames, m_M_e);
    true_c_M_o(r, m_M_e, pan, tilt, c_M_o);
    m->n = seen_core(r->xyz, r->normal, r->dots, c_M_o, r->true_cam, r->size, r->margin, r->min_cos, m->uv, m->rows);
    m->t = at, m->pan = pan, m->tilt = tilt;
    if (m->n == 0 || r->noise_px == 0.0 || r->noise_mode == NOISE_NONE)
        return LOOP_DONE;
    long used = (long)st->cursor[0], need = (r->noise_mode == NOISE_MODEL ? 4 : 2) * m->n;
    if (used + need > n_draws)
        return LOOP_DRAWS;
    const double *z = draws + used;
    if (r->noise_mode == NOISE_GAUSSIAN) {
        for (Py_ssize_t i = 0; i < 2 * m->n; i++)
            m->uv[i] += r->noise_px * z[i];
    } else {
        double rows[LOOP_MAX_DOTS], added[2 * LOOP_MAX_DOTS];
        for (Py_ssize_t i = 0; i < m->n; i++)
            rows[i] = (double)m->rows[i];
        dot_noise_core(r->noise, r->true_cam[5], r->true_cam[6], r->noise_px, r->discs, c_M_o, rows, m->n, m->uv, z,
                       st->dot_state, r->dots, st->shape, r->shape_px, r->shape_rad, added);
        for (Py_ssize_t i = 0; i < 2 * m->n; i++)
            m->uv[i] += added[i];
    }
    st->cursor[0] = (double)(used + need);
    return LOOP_DONE;
}

/* λ(x) of control.laws.AdaptiveGain */
static double adaptive_gain(const Run *r, double x)
{
    double a = r->at_zero - r->at_infinity;
    return a == 0 ? r->at_zero : a * exp(-(r->slope / a) * x) + r->at_infinity;
}

/* P − P_d, control.laws.feature_error */
static void feature_error(const double *m_M_oc, const double *m_M_od, double e[6])
{
    double R[9];
    for (int i = 0; i < 3; i++) {
        e[i] = m_M_oc[4 * i + 3] - m_M_od[4 * i + 3];
        for (int j = 0; j < 3; j++) /* od_R_oc = m_R_odᵀ m_R_oc */
            R[3 * i + j] = m_M_od[i] * m_M_oc[j] + m_M_od[4 + i] * m_M_oc[4 + j] + m_M_od[8 + i] * m_M_oc[8 + j];
    }
    thetau(R, e + 3);
}

/* Servo._filtered: the pose the law is fed (into out), the filter's window advanced */
static void filtered(const Run *r, State *st, const double *m_M_oc, double *out)
{
    memcpy(out, m_M_oc, 16 * sizeof(double));
    long n = r->filter_frames;
    if (n == 1)
        return;
    double *count = st->poses, *ring = st->poses + 1;
    if ((long)*count == n)
        memmove(ring, ring + 16, 16 * (n - 1) * sizeof(double)), *count -= 1;
    memcpy(ring + 16 * (long)*count, m_M_oc, 16 * sizeof(double));
    *count += 1;
    long k = (long)st->recent[0];
    if (k != r->window || *count < 2)
        return;
    double mm = 0.0, deg = 0.0;
    for (long i = 0; i < k; i++)
        mm += st->recent[1 + 2 * i];
    for (long i = 0; i < k; i++)
        deg += st->recent[2 + 2 * i];
    if (!(mm / k < SLOW * r->translation_mm && deg / k < SLOW * r->rotation_deg))
        return;
    double w[3] = {0, 0, 0}, t[3] = {0, 0, 0}, R[9], D[9], u[3], mean[9];
    for (long p = 0; p < (long)*count; p++) {
        const double *M = ring + 16 * p;
        for (int i = 0; i < 3; i++)
            for (int j = 0; j < 3; j++) /* R.T @ M[:3, :3] */
                D[3 * i + j] = m_M_oc[i] * M[j] + m_M_oc[4 + i] * M[4 + j] + m_M_oc[8 + i] * M[8 + j];
        thetau(D, u);
        for (int i = 0; i < 3; i++)
            w[i] += u[i], t[i] += M[4 * i + 3];
    }
    for (int i = 0; i < 3; i++)
        w[i] /= *count, t[i] /= *count;
    rotation(w, R);
    for (int i = 0; i < 3; i++) {
        for (int j = 0; j < 3; j++)
            mean[3 * i + j] = m_M_oc[4 * i] * R[j] + m_M_oc[4 * i + 1] * R[3 + j] + m_M_oc[4 * i + 2] * R[6 + j];
        for (int j = 0; j < 3; j++)
            out[4 * i + j] = mean[3 * i + j];
        out[4 * i + 3] = t[i];
    }
}

/* x (n ≤ 6) minimising |A x − b| for A (m×n, row-major, m ≥ n) by Householder's QR, A and b
 * overwritten: numpy.linalg.lstsq where A has full rank; 0 where its rank is short (there lstsq's
 * minimum-norm solution is the per-run loop's) */
static int least_squares(double *A, double *b, long m, int n, double *x)
{
    double diag[6], largest = 0.0;
    if (m < n)
        return 0;
    for (int k = 0; k < n; k++) {
        double norm = 0.0;
        for (long i = k; i < m; i++)
            norm += A[n * i + k] * A[n * i + k];
        norm = sqrt(norm);
        if (norm == 0.0)
            return 0;
        double alpha = A[n * k + k] > 0 ? -norm : norm, vv = 0.0;
        A[n * k + k] -= alpha; /* v = a_k − α e_k, in column k from row k */
        for (long i = k; i < m; i++)
            vv += A[n * i + k] * A[n * i + k];
        for (int j = k + 1; j <= n; j++) { /* H = I − 2 v vᵀ / vᵀv on the columns after k, then on b */
            double dot = 0.0;
            for (long i = k; i < m; i++)
                dot += A[n * i + k] * (j < n ? A[n * i + j] : b[i]);
            dot *= 2.0 / vv;
            for (long i = k; i < m; i++)
                if (j < n)
                    A[n * i + j] -= dot * A[n * i + k];
                else
                    b[i] -= dot * A[n * i + k];
        }
        diag[k] = alpha, largest = fabs(alpha) > largest ? fabs(alpha) : largest;
    }
    for (int k = n - 1; k >= 0; k--) { /* R x = (Qᵀ b)[:n] */
        if (fabs(diag[k]) <= 1e-12 * largest)
            return 0;
        double sum = b[k];
        for (int j = k + 1; j < n; j++)
            sum -= A[n * k + j] * x[j];
        x[k] = sum / diag[k];
    }
    return 1;
}

/* a point's two rows of control.ibvs.point_interaction at normalised (x, y), depth Z, added
 * `weight` times to L (2×6) */
static void add_point_rows(double x, double y, double Z, double weight, double *L)
{
    double inv = 1.0 / Z;
    double rows[12] = {-inv, 0.0, x * inv, x * y, -(1 + x * x), y, 0.0, -inv, y * inv, 1 + y * y, -x * y, -x};
    for (int i = 0; i < 12; i++)
        L[i] += weight * rows[i];
}

/* P = M p (M 4×4, p a point) */
static void transform_point(const double *M, const double *p, double P[3])
{
    for (int i = 0; i < 3; i++)
        P[i] = M[4 * i] * p[0] + M[4 * i + 1] * p[1] + M[4 * i + 2] * p[2] + M[4 * i + 3];
}

/* Servo._feature_law: IBVS (control.ibvs) or 2½-D (control.hybrid) towards the goal, from the pose
 * c_M_o and the dots seen m: the target's twist in F_m (twist); 0 where the per-run loop is needed */
static int feature_law(const Run *r, const State *st, const Seen *m, const double *c_M_o, const double *pt_M_cc,
                       double gain, double twist[6])
{
    double cc_M_pt[16], cc_M_ci[16], cc_M_od[16], v_w[6];
    long goal = (long)st->goal[0];
    rigid_inverse(pt_M_cc, cc_M_pt);
    matmul4(cc_M_pt, r->pt_M_ci, cc_M_ci);
    matmul4(cc_M_ci, r->ci_goal + 16 * goal, cc_M_od); /* (10): the goal as the current camera sees it */
    if (r->law == LAW_HYBRID) {
        double P[3], D[3], e[6], R[9], L[36] = {0}, Lw[9];
        transform_point(c_M_o, r->o_P_r, P);
        transform_point(cc_M_od, r->o_P_r, D);
        e[0] = P[0] / P[2] - D[0] / D[2], e[1] = P[1] / P[2] - D[1] / D[2], e[2] = log(P[2] / D[2]);
        for (int i = 0; i < 3; i++) /* c_R_o c_R_odᵀ */
            for (int j = 0; j < 3; j++)
                R[3 * i + j] = c_M_o[4 * i] * cc_M_od[4 * j] + c_M_o[4 * i + 1] * cc_M_od[4 * j + 1] +
                               c_M_o[4 * i + 2] * cc_M_od[4 * j + 2];
        thetau(R, e + 3);
        double X = P[0], Y = P[1], Z = P[2];
        double A[9] = {1.0 / Z, 0.0, -X / Z / Z, 0.0, 1.0 / Z, -Y / Z / Z, 0.0, 0.0, 1.0 / Z};
        double S[9] = {0.0, -Z, Y, Z, 0.0, -X, -Y, X, 0.0}; /* skew(P) */
        L_omega(e + 3, Lw);
        for (int i = 0; i < 3; i++)
            for (int j = 0; j < 3; j++) {
                L[6 * i + j] = A[3 * i + j];
                L[6 * i + 3 + j] = -(A[3 * i] * S[j] + A[3 * i + 1] * S[3 + j] + A[3 * i + 2] * S[6 + j]);
                L[6 * (3 + i) + 3 + j] = Lw[3 * i + j];
            }
        memcpy(v_w, e, sizeof v_w);
        if (solve(L, v_w, 6) < 0)
            return 0;
        for (int i = 0; i < 6; i++)
            v_w[i] *= -gain;
    } else {
        double L[2 * LOOP_MAX_DOTS * 6];
        double s[2 * LOOP_MAX_DOTS], e[2 * LOOP_MAX_DOTS], work[4 * LOOP_MAX_DOTS];
        int learnt = r->has_learnt && goal == 0;
        normalize_core(m->uv, m->n, r->believed_cam, 20, s, work);
        long kept = 0;
        for (Py_ssize_t i = 0; i < m->n; i++) {
            const double *o_P = r->b_xyz + 3 * m->rows[i];
            double D[3];
            if (learnt) { /* the learnt dots carried by the head's motion since */
                if (r->learnt[4 * m->rows[i]] == 0.0)
                    continue;
                transform_point(cc_M_ci, r->learnt + 4 * m->rows[i] + 1, D);
            } else {
                transform_point(cc_M_od, o_P, D);
            }
            double x = s[2 * i], y = s[2 * i + 1], xd = D[0] / D[2], yd = D[1] / D[2];
            double Z = c_M_o[8] * o_P[0] + c_M_o[9] * o_P[1] + c_M_o[10] * o_P[2] + c_M_o[11];
            double *rows = L + 12 * kept;
            memset(rows, 0, 12 * sizeof(double));
            if (r->depth == DEPTH_CURRENT)
                add_point_rows(x, y, Z, 1.0, rows);
            else if (r->depth == DEPTH_DESIRED)
                add_point_rows(xd, yd, D[2], 1.0, rows);
            else
                add_point_rows(x, y, Z, 0.5, rows), add_point_rows(xd, yd, D[2], 0.5, rows);
            e[2 * kept] = x - xd, e[2 * kept + 1] = y - yd;
            kept++;
        }
        if (!least_squares(L, e, 2 * kept, 6, v_w))
            return 0;
        for (int i = 0; i < 6; i++)
            v_w[i] *= gain;
    }
    /* about the target's origin, V = v + ω × c_T_o, then in F_m */
    double V[6], m_R_cc[9];
    const double *w = v_w + 3;
    V[0] = v_w[0] + (w[1] * c_M_o[11] - w[2] * c_M_o[7]);
    V[1] = v_w[1] + (w[2] * c_M_o[3] - w[0] * c_M_o[11]);
    V[2] = v_w[2] + (w[0] * c_M_o[7] - w[1] * c_M_o[3]);
    V[3] = w[0], V[4] = w[1], V[5] = w[2];
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++)
            m_R_cc[3 * i + j] = r->m_M_pt[4 * i] * pt_M_cc[j] + r->m_M_pt[4 * i + 1] * pt_M_cc[4 + j] +
                                r->m_M_pt[4 * i + 2] * pt_M_cc[8 + j];
    for (int part = 0; part < 2; part++)
        for (int i = 0; i < 3; i++)
            twist[3 * part + i] = m_R_cc[3 * i] * V[3 * part] + m_R_cc[3 * i + 1] * V[3 * part + 1] +
                                  m_R_cc[3 * i + 2] * V[3 * part + 2];
    return 1;
}

/* robot.ik.ik on the believed arm, without its restarts and its search about a singularity: q̂ into q;
 * 1 solved, 0 when the per-run loop's longer paths are needed */
static int joints(const Run *r, const double *m_M_e, const double *near, int has_near, double *q, double *work)
{
    long nq = r->nq;
    const double *ref = has_near ? near : r->middle;
    if (r->ik_mode != IK_CHAIN) {
        double Q[8 * 6];
        int singular = 0;
        int count = (r->ik_mode == IK_GANTRY6 ? ik_gantry6_core : ik_rov_arm6_core)(m_M_e, has_near,
                                                                                      has_near ? near[3] : 0.0, Q,
                                                                                      &singular);
        Py_ssize_t order[64];
        int kept = ik_select_core(Q, count, nq, r->b_lower, r->b_upper, r->turn, ref, order);
        if (!kept)
            return 0; /* unreachable */
        memcpy(q, Q + nq * order[0], nq * sizeof(double));
        return 1;
    }
    for (long j = 0; j < nq; j++) {
        double x = ref[j] > r->search_lower[j] ? ref[j] : r->search_lower[j];
        q[j] = x < r->search_upper[j] ? x : r->search_upper[j]; /* np.minimum(np.maximum(ref, lo), up) */
    }
    double ratio = NAN;
    int code = dls_chain_core(r->believed_chain, r->n_believed, m_M_e, q, nq, r->search_lower, r->search_upper,
                              r->ik_tol, r->ik_iterations, work, &ratio);
    if (code != DLS_CONVERGED || ratio < CROWDED)
        return 0;
    for (long j = 0; j < nq; j++)
        if (r->continuous[j] != 0.0)
            q[j] = ref[j] + py_mod(q[j] - ref[j] + M_PI, 2 * M_PI) - M_PI;
    return 1;
}

/* One Servo.step on measurement m: qdot and the head's rates, or the loop's status (≥ 0) when it
 * stops (-1 runs on; -2 hands the run back, its state no longer to be used) */
static int servo_step(const Run *r, State *st, const Seen *m, int first, double *qdot, double rates[2],
                      double *work, double *frames)
{
    long nq = r->nq;
    double c_M_o[16];
    memcpy(c_M_o, st->c_M_o, sizeof c_M_o);
    if (!first) {
        double o_P[3 * LOOP_MAX_DOTS], uv[2 * LOOP_MAX_DOTS], out[58 + 2 * LOOP_MAX_DOTS], cost;
        long it;
        int converged, std_ok;
        for (Py_ssize_t i = 0; i < m->n; i++) {
            memcpy(o_P + 3 * i, r->b_xyz + 3 * m->rows[i], 3 * sizeof(double));
            uv[2 * i] = m->uv[2 * i], uv[2 * i + 1] = m->uv[2 * i + 1];
        }
        int code = warm_core(o_P, uv, (int)m->n, r->believed_cam, c_M_o, r->rank_tol, r->restart_rms, 0, out, work,
                             &cost, &it, &converged, &std_ok);
        if (code == WARM_TOO_FEW || code == WARM_DEGENERATE)
            return LOOP_TARGET_LOST;
        if (code != WARM_OK)
            return -2;
        memcpy(c_M_o, out, sizeof c_M_o);
    }
    double pt_M_cc[16], a[16], m_M_oc[16], m_M_ec[16], q[LOOP_MAX_Q];
    head_pose(&r->believed_head, m->pan, m->tilt, pt_M_cc);
    matmul4(r->m_M_pt, pt_M_cc, a);
    matmul4(a, c_M_o, m_M_oc); /* eq. (6) inverted */
    matmul4(m_M_oc, r->o_M_e, m_M_ec);
    int previous = st->has_q_hat[0] != 0.0; /* q̂ nearest the previous, else the operator's q0, else the middle */
    if (!joints(r, m_M_ec, previous ? st->q_hat : r->q0, previous || r->has_q0, q, work))
        return -2;
    /* the law: eq. (5) on the filtered pose, or IBVS or 2½-D; the error P − P_d judged either way */
    double fed[16], e[6], twist[6];
    const double *m_M_od = r->goal + 16 * (long)st->goal[0];
    if (r->law == LAW_PBVS)
        filtered(r, st, m_M_oc, fed);
    else
        memcpy(fed, m_M_oc, sizeof fed);
    feature_error(fed, m_M_od, e);
    double gain = adaptive_gain(r, sqrt(e[0] * e[0] + e[1] * e[1] + e[2] * e[2] + e[3] * e[3] + e[4] * e[4] +
                                        e[5] * e[5]));
    if (r->law != LAW_PBVS) {
        if (!feature_law(r, st, m, c_M_o, pt_M_cc, gain, twist))
            return -2;
    } else {
        for (int i = 0; i < 3; i++)
            twist[i] = -gain * e[i];
        for (int i = 0; i < 3; i++)
            twist[3 + i] = -gain * (fed[4 * i] * e[3] + fed[4 * i + 1] * e[4] + fed[4 * i + 2] * e[5]);
    }
    /* eq. (9) at q̂: the effector's twist, then q̇ by damped least squares */
    double M[16], J[6 * LOOP_MAX_Q], Jl[6 * LOOP_MAX_Q], V[6], c[3], x[3];
    chain_frames_core(r->believed_chain, r->n_believed, q, frames, M);
    chain_jacobian_core(r->believed_chain, r->n_believed, frames, M, nq, Jl);
    for (long k = 0; k < nq; k++) /* LOCAL → LOCAL_WORLD_ALIGNED: both parts turned by m_R_e */
        for (int part = 0; part < 2; part++)
            for (int i = 0; i < 3; i++)
                J[nq * (3 * part + i) + k] = M[4 * i] * Jl[nq * (3 * part) + k] +
                                             M[4 * i + 1] * Jl[nq * (3 * part + 1) + k] +
                                             M[4 * i + 2] * Jl[nq * (3 * part + 2) + k];
    for (int i = 0; i < 3; i++) /* ec_R_m Ω */
        x[i] = M[i] * twist[3] + M[4 + i] * twist[4] + M[8 + i] * twist[5];
    const double *T = r->e_T_o;
    c[0] = T[1] * x[2] - T[2] * x[1], c[1] = T[2] * x[0] - T[0] * x[2], c[2] = T[0] * x[1] - T[1] * x[0];
    for (int i = 0; i < 3; i++)
        V[i] = twist[i] + (M[4 * i] * c[0] + M[4 * i + 1] * c[1] + M[4 * i + 2] * c[2]), V[3 + i] = twist[3 + i];
    if (!damped_least_squares_core(J, V, nq, 1e-6, 1, qdot))
        return -2;
    rates[0] = rates[1] = 0.0;
    double total[2] = {st->total[0], st->total[1]};
    if (r->pantilt_control && m->n) {
        double centre[2];
        centre_of(m->uv, m->n, centre);
        if (!head_rates_of(r, centre, pt_M_cc, m->pan, r->pan_mu, total, rates))
            return -2;
    }
    /* committed: the pose, q̂, the centring law's sum */
    memcpy(st->c_M_o, c_M_o, sizeof c_M_o);
    memcpy(st->q_hat, q, nq * sizeof(double));
    st->has_q_hat[0] = 1.0, st->total[0] = total[0], st->total[1] = total[1];
    double e_mm = 1e3 * sqrt(e[0] * e[0] + e[1] * e[1] + e[2] * e[2]);
    double e_deg = sqrt(e[3] * e[3] + e[4] * e[4] + e[5] * e[5]) * (180.0 / M_PI);
    for (long j = 0; j < nq; j++)
        if (!isfinite(qdot[j]))
            return LOOP_DIVERGED;
    if (e_mm > DIVERGED_MM)
        return LOOP_DIVERGED;
    /* Servo._finished: the mean error over the window under the thresholds reaches the goal */
    long k = (long)st->recent[0];
    if (k == r->window)
        memmove(st->recent + 1, st->recent + 3, 2 * (k - 1) * sizeof(double)), k--;
    st->recent[1 + 2 * k] = e_mm, st->recent[2 + 2 * k] = e_deg, k++;
    st->recent[0] = (double)k;
    double mm = 0.0, deg = 0.0;
    for (long i = 0; i < k; i++)
        mm += st->recent[1 + 2 * i];
    for (long i = 0; i < k; i++)
        deg += st->recent[2 + 2 * i];
    if (k == r->window && mm / k < r->translation_mm && deg / k < r->rotation_deg) {
        if ((long)st->goal[0] + 1 < r->goals) {
            st->goal[0] += 1, st->recent[0] = 0.0, st->poses[0] = 0.0;
            return -1;
        }
        return LOOP_CONVERGED + 100; /* converged, after this iteration's log */
    }
    return -1;
}

/* HeadPlant.step */
static void head_step(const Run *r, double *head, const double rates[2])
{
    for (int i = 0; i < 2; i++) {
        double rate = rates[i] < -r->rate_limit ? -r->rate_limit : (rates[i] > r->rate_limit ? r->rate_limit : rates[i]);
        double a = head[i] + rate * r->dt;
        head[i] = a < -r->head_limit ? -r->head_limit : (a > r->head_limit ? r->head_limit : a);
    }
}

/* World.apply: the arm's plant (its delay line, its noise drawn from arm_draws) and the head's */
static int apply(const Run *r, State *st, const double *qdot, const double rates[2], const double *arm_draws,
                 Py_ssize_t n_arm)
{
    long nq = r->nq;
    double cmd[LOOP_MAX_Q], limit[LOOP_MAX_Q];
    if (r->delay > 0) { /* the queue: its head index, then delay commands */
        long head = (long)st->queue[0];
        double *slot = st->queue + 1 + nq * head;
        memcpy(cmd, slot, nq * sizeof(double));
        memcpy(slot, qdot, nq * sizeof(double));
        st->queue[0] = (double)((head + 1) % r->delay);
    } else {
        memcpy(cmd, qdot, nq * sizeof(double));
    }
    const double *noise = NULL;
    double scaled[LOOP_MAX_Q];
    if (r->arm_noise != 0.0) {
        long used = (long)st->cursor[1];
        if (used + nq > n_arm)
            return -3;
        for (long j = 0; j < nq; j++)
            scaled[j] = r->arm_noise * arm_draws[used + j];
        noise = scaled;
        st->cursor[1] = (double)(used + nq);
    }
    arm_step_core(cmd, r->gains, nq, r->dead_band, r->saturation, r->alpha, noise, r->dt, st->q, r->lower, r->upper,
                  st->applied, limit);
    head_step(r, st->head, rates);
    for (long j = 0; j < nq; j++)
        if (limit[j] > 0.0)
            return LOOP_JOINT_LIMIT;
    return -1;
}

/* experiment.loop.centre_head: the head turned until the dots' centre is within 0.2 px of the
 * image's, the arm still at q (the dots projected without noise, the operator's centring law
 * without its integrator); 0 when the head's least squares are needed */
static int centre_head(const Run *r, const double *q, double *head, long iterations, double *frames)
{
    double m_M_e[16], c_M_o[16], uv[2 * LOOP_MAX_DOTS], pt_M_c[16], total[2] = {0.0, 0.0};
    Py_ssize_t rows[LOOP_MAX_DOTS];
    chain_frames_core(r->true_chain, r->n_true, q, frames, m_M_e);
    for (long it = 0; it < iterations; it++) {
        true_c_M_o(r, m_M_e, head[0], head[1], c_M_o);
        Py_ssize_t n = seen_core(r->xyz, r->normal, r->dots, c_M_o, r->true_cam, r->size, r->margin, r->min_cos, uv,
                                 rows);
        if (n == 0)
            return 1;
        double centre[2], rates[2];
        centre_of(uv, n, centre);
        double du = centre[0] - r->believed_cam[3], dv = centre[1] - r->believed_cam[4];
        if (sqrt(du * du + dv * dv) < 0.2)
            return 1;
        head_pose(&r->believed_head, head[0], head[1], pt_M_c);
        if (!head_rates_of(r, centre, pt_M_c, head[0], 0.0, total, rates)) /* the operator's law: no integrator */
            return 0;
        head_step(r, head, rates);
    }
    return 1;
}

/* feature_centre(p, q, head, iterations) -> bool: centre_head on the head's angles (2, in place);
 * False where the caller's centring is to run instead (from the angles it had) */
static PyObject *k_feature_centre(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    Call c;
    Doubles p, q, head;
    long iterations;
    if (!(call_begin(&c, "feature_centre", args, nargs, 4) && arg_doubles(&c, 0, "p", &p) &&
          arg_doubles(&c, 1, "q", &q) && arg_doubles_out(&c, 2, "head", &head) && arg_long(&c, 3, &iterations)))
        return call_end(&c, NULL);
    Run r;
    if (!arg_sizes(&c, read_run(p.data, p.n, &r) && q.n == r.nq && head.n == 2,
                   "p as experiment/compiled_loop.py writes it, q (nq), head (2)"))
        return call_end(&c, NULL);
    double *frames = call_work(&c, sizeof(double) * 16 * (r.n_true + 1));
    if (!frames)
        return call_end(&c, NULL);
    return call_end(&c, PyBool_FromLong(centre_head(&r, q.data, head.data, iterations, frames)));
}

/* feature_loop(p, state, first_uv, draws, arm_draws, log) -> (code, status): the loop from
 * iteration state.k on. code LOOP_DONE with the run's status, LOOP_PYTHON (the per-run loop is to
 * run it), LOOP_DRAWS (more normals wanted: state says where it stopped, call again). first_uv: the
 * first measurement (t, pan, tilt, n, rows (n), uv (2n)), which start() posed. log: per iteration
 * q (nq), pan, tilt, m_M_o (16), c_M_o (16). */
static PyObject *k_feature_loop(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    Call c;
    Doubles p, s, first, draws, arm_draws, log;
    if (!(call_begin(&c, "feature_loop", args, nargs, 6) && arg_doubles(&c, 0, "p", &p) &&
          arg_doubles_out(&c, 1, "state", &s) && arg_doubles(&c, 2, "first", &first) &&
          arg_doubles(&c, 3, "draws", &draws) && arg_doubles(&c, 4, "arm_draws", &arm_draws) &&
          arg_doubles_out(&c, 5, "log", &log)))
        return call_end(&c, NULL);
    Run r;
    State st;
    if (!arg_sizes(&c, read_run(p.data, p.n, &r) && r.goals > 0, "p as experiment/compiled_loop.py writes it") ||
        !arg_sizes(&c, read_state(s.data, s.n, &r, &st), "state as experiment/compiled_loop.py writes it"))
        return call_end(&c, NULL);
    long nq = r.nq, row = nq + 2 + 32, n = r.n_true > r.n_believed ? r.n_true : r.n_believed;
    size_t work_n = 28 * LOOP_MAX_DOTS + 16 * n + nq * nq + 9 * nq + 64;
    double *work = call_work(&c, sizeof(double) * (work_n + 16 * (n + 1)));
    if (!work)
        return call_end(&c, NULL);
    double *frames = work + work_n;
    int code = LOOP_DONE, status = LOOP_MAX_ITERATIONS;
    Seen m;
    for (long k = (long)*st.k; k < r.max_iterations; k++) {
        if ((long)((k + 1) * (double)row) > log.n) {
            code = LOOP_PYTHON;
            break;
        }
        double t = (double)k * r.dt;
        int is_first = k == 0;
        if (is_first) {
            m.t = first.data[0], m.pan = first.data[1], m.tilt = first.data[2], m.n = (Py_ssize_t)first.data[3];
            for (Py_ssize_t i = 0; i < m.n; i++)
                m.rows[i] = (Py_ssize_t)first.data[4 + i];
            memcpy(m.uv, first.data + 4 + m.n, 2 * m.n * sizeof(double));
        } else {
            /* the latency's states kept to go back: more draws wanted comes before the tracker's state changes */
            double saved[2 + LOOP_MAX_STATES * (3 + LOOP_MAX_Q)];
            long states_n = 2 + states_capacity(&r) * (3 + nq);
            memcpy(saved, st.states, states_n * sizeof(double));
            int measured = measure(&r, &st, t, draws.data, draws.n, frames, &m);
            if (measured != LOOP_DONE) {
                memcpy(st.states, saved, states_n * sizeof(double));
                *st.k = (double)k;
                code = measured;
                break;
            }
        }
        double q_before[LOOP_MAX_Q], qdot[LOOP_MAX_Q], rates[2];
        memcpy(q_before, st.q, nq * sizeof(double));
        int stepped = servo_step(&r, &st, &m, is_first, qdot, rates, work, frames);
        if (stepped == -2) {
            code = LOOP_PYTHON;
            break;
        }
        *st.t = m.t;
        if (stepped >= 0 && stepped < 100) { /* stopped without a law: nothing logged */
            status = stepped;
            *st.k = (double)k;
            break;
        }
        double *out = log.data + row * k, m_M_e[16];
        memcpy(out, q_before, nq * sizeof(double));
        out[nq] = st.head[0], out[nq + 1] = st.head[1];
        chain_frames_core(r.true_chain, r.n_true, st.q, frames, m_M_e);
        matmul4(m_M_e, r.true_e_M_o, out + nq + 2);
        true_c_M_o(&r, m_M_e, st.head[0], st.head[1], out + nq + 18);
        *st.k = (double)(k + 1);
        if (stepped == LOOP_CONVERGED + 100) {
            status = LOOP_CONVERGED;
            break;
        }
        int applied = apply(&r, &st, qdot, rates, arm_draws.data, arm_draws.n);
        if (applied == -3) {
            code = LOOP_PYTHON; /* the caller gives the arm's draws for every iteration: not reached */
            break;
        }
        if (applied == LOOP_JOINT_LIMIT) {
            status = LOOP_JOINT_LIMIT;
            break;
        }
    }
    st.status[0] = (double)status;
    return call_end(&c, Py_BuildValue("(ii)", code, status));
}

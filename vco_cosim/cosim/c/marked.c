/*
 * Marked FMI calls for the Python slaves (vco_cosim/cosim/slaves.py): each function marks
 * the breadcrumb (vco_cosim/cosim/breadcrumb.py) - seq += 1, state = code - calls the
 * FMU's function and marks its return (state = -code). The marks cost a few stores here,
 * where in Python they would cost about as much as the ctypes call itself.
 */
#include <stddef.h>

typedef struct {
    volatile long seq;
    volatile long state;
    volatile double t;
} vco_crumb;

typedef struct {
    void *fn;        /* the FMU's fmi2GetReal, fmi2SetReal, ... */
    void *component;
    vco_crumb *crumb;
    long code;       /* slave code | call id */
} vco_marked;

typedef int (*get_real_t)(void *, const unsigned int *, size_t, double *);
typedef int (*set_real_t)(void *, const unsigned int *, size_t, const double *);
typedef int (*set_der_t)(void *, const unsigned int *, size_t, const int *, const double *);
typedef int (*do_step_t)(void *, double, double, int);

#define ENTER(m) ((m)->crumb->seq++, (m)->crumb->state = (m)->code)
#define LEAVE(m) ((m)->crumb->state = -(m)->code)

int vco_marked_get_real(const vco_marked *m, const unsigned int *vr, size_t n, double *v)
{
    int st;
    ENTER(m);
    st = ((get_real_t)m->fn)(m->component, vr, n, v);
    LEAVE(m);
    return st;
}

int vco_marked_set_real(const vco_marked *m, const unsigned int *vr, size_t n, const double *v)
{
    int st;
    ENTER(m);
    st = ((set_real_t)m->fn)(m->component, vr, n, v);
    LEAVE(m);
    return st;
}

int vco_marked_set_der(const vco_marked *m, const unsigned int *vr, size_t n, const int *order,
                       const double *v)
{
    int st;
    ENTER(m);
    st = ((set_der_t)m->fn)(m->component, vr, n, order, v);
    LEAVE(m);
    return st;
}

int vco_marked_do_step(const vco_marked *m, double t, double h, int no_prior)
{
    int st;
    m->crumb->t = t;
    ENTER(m);
    st = ((do_step_t)m->fn)(m->component, t, h, no_prior);
    LEAVE(m);
    m->crumb->t = t + h; /* where the FMU now is, for the calls that follow */
    return st;
}

/* A kernel call's arguments: the count checked, arrays taken through the buffer protocol, scalars
 * converted, the sizes checked, work memory taken; and one way out, call_end, which gives back
 * every buffer and the work memory whatever happened before it.
 *
 * call_begin and the arg_ functions return 1 on success and 0 with the Python error set, so that a
 * wrapper's arguments read as one chain that stops at the first failure:
 *
 *     Call c;
 *     Doubles M, out;
 *     if (!(call_begin(&c, "inverse", args, nargs, 2) && arg_doubles(&c, 0, "a_M_b", &M)
 *           && arg_doubles_out(&c, 1, "out", &out)
 *           && arg_sizes(&c, M.n == 16 && out.n == 16, "a_M_b (4,4), out (4,4)")))
 *         return call_end(&c, NULL);
 *     rigid_inverse(M.data, out.data);
 *     return call_end(&c, Py_NewRef(Py_None));
 *
 * Arrays are C-contiguous float64 (the Python side makes sure) or, for images, C-contiguous 2-D
 * uint8; results go into float64 buffers the caller allocates, so no NumPy headers are needed.
 */
#ifndef VSERVO_ARGS_H
#define VSERVO_ARGS_H

#define PY_SSIZE_T_CLEAN
#include <Python.h>

enum { CALL_BUFFERS = 10 }; /* the most arrays a kernel takes */

typedef struct {
    const char *kernel; /* its name, for the messages */
    PyObject *const *args;
    Py_buffer held[CALL_BUFFERS];
    int count; /* buffers held */
    void *work;
} Call;

typedef struct {
    double *data;
    Py_ssize_t n; /* number of doubles */
} Doubles;

typedef struct {
    const unsigned char *data;
    Py_ssize_t h, w;
} Image;

/* A TypeError unless there are `expected` arguments; the call then holds nothing. */
static int call_begin(Call *c, const char *kernel, PyObject *const *args, Py_ssize_t nargs, Py_ssize_t expected);

/* Argument i as a float64 array, read-only or written (`what` names it in a TypeError). */
static int arg_doubles(Call *c, int i, const char *what, Doubles *d);
static int arg_doubles_out(Call *c, int i, const char *what, Doubles *d);
/* Argument i as float64 (read-only) or None: *given says which. */
static int arg_optional_doubles(Call *c, int i, const char *what, Doubles *d, int *given);
/* Argument i as a C-contiguous 2-D uint8 image. */
static int arg_image(Call *c, int i, const char *what, Image *im);

static int arg_double(Call *c, int i, double *x);
static int arg_long(Call *c, int i, long *x);
static int arg_bool(Call *c, int i, int *x);
/* Argument i as a float or None: *given says which, *x is 0 for None. */
static int arg_optional_double(Call *c, int i, double *x, int *given);

/* A ValueError "kernel: shapes" unless ok. */
static int arg_sizes(Call *c, int ok, const char *shapes);

/* bytes of work memory, given back by call_end (NULL with MemoryError set when there is none). */
static void *call_work(Call *c, size_t bytes);

/* Every buffer and the work memory given back; returns result (NULL after an error). */
static PyObject *call_end(Call *c, PyObject *result);

/* A new list of the count indices (NULL with the error set). */
static PyObject *index_list(const Py_ssize_t *indices, Py_ssize_t count);

#endif

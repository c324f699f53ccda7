/* A kernel call's arguments (args.h): buffers taken, checked and given back in one place. */
#include "args.h"

#include <string.h>

static int call_begin(Call *c, const char *kernel, PyObject *const *args, Py_ssize_t nargs, Py_ssize_t expected)
{
    c->kernel = kernel, c->args = args, c->count = 0, c->work = NULL;
    if (nargs != expected) {
        PyErr_Format(PyExc_TypeError, "%s takes %zd arguments (%zd given)", kernel, expected, nargs);
        return 0;
    }
    return 1;
}

/* argument i through the buffer protocol, held by the call until call_end */
static Py_buffer *take(Call *c, int i, int flags)
{
    if (c->count == CALL_BUFFERS) {
        PyErr_Format(PyExc_SystemError, "%s: more than %d arrays", c->kernel, CALL_BUFFERS);
        return NULL;
    }
    Py_buffer *view = &c->held[c->count];
    if (PyObject_GetBuffer(c->args[i], view, flags) < 0)
        return NULL;
    c->count++;
    return view;
}

static int doubles(Call *c, int i, const char *what, Doubles *d, int writable)
{
    Py_buffer *view = take(c, i, PyBUF_C_CONTIGUOUS | PyBUF_FORMAT | (writable ? PyBUF_WRITABLE : 0));
    if (!view)
        return 0;
    if (view->itemsize != 8 || view->format == NULL || strcmp(view->format, "d") != 0) {
        PyErr_Format(PyExc_TypeError, "%s: %s: expected a C-contiguous float64 array", c->kernel, what);
        return 0;
    }
    d->data = (double *)view->buf;
    d->n = view->len / 8;
    return 1;
}

static int arg_doubles(Call *c, int i, const char *what, Doubles *d) { return doubles(c, i, what, d, 0); }

static int arg_doubles_out(Call *c, int i, const char *what, Doubles *d) { return doubles(c, i, what, d, 1); }

static int arg_optional_doubles(Call *c, int i, const char *what, Doubles *d, int *given)
{
    *given = c->args[i] != Py_None;
    d->data = NULL, d->n = 0;
    return !*given || doubles(c, i, what, d, 0);
}

static int arg_image(Call *c, int i, const char *what, Image *im)
{
    Py_buffer *view = take(c, i, PyBUF_C_CONTIGUOUS | PyBUF_FORMAT);
    if (!view)
        return 0;
    if (view->itemsize != 1 || view->ndim != 2 || !view->format || strcmp(view->format, "B") != 0) {
        PyErr_Format(PyExc_TypeError, "%s: %s must be a C-contiguous uint8 image", c->kernel, what);
        return 0;
    }
    im->data = view->buf, im->h = view->shape[0], im->w = view->shape[1];
    return 1;
}

static int arg_double(Call *c, int i, double *x)
{
    *x = PyFloat_AsDouble(c->args[i]);
    return !(*x == -1.0 && PyErr_Occurred());
}

static int arg_long(Call *c, int i, long *x)
{
    *x = PyLong_AsLong(c->args[i]);
    return !(*x == -1 && PyErr_Occurred());
}

static int arg_bool(Call *c, int i, int *x)
{
    *x = PyObject_IsTrue(c->args[i]);
    return *x >= 0;
}

static int arg_optional_double(Call *c, int i, double *x, int *given)
{
    *given = c->args[i] != Py_None;
    *x = 0.0;
    return !*given || arg_double(c, i, x);
}

static int arg_sizes(Call *c, int ok, const char *shapes)
{
    if (!ok)
        PyErr_Format(PyExc_ValueError, "%s: %s", c->kernel, shapes);
    return ok;
}

static void *call_work(Call *c, size_t bytes)
{
    if (c->work) /* one allocation a call: a second replaces the first */
        PyMem_Free(c->work);
    c->work = PyMem_Malloc(bytes);
    if (!c->work)
        PyErr_NoMemory();
    return c->work;
}

static PyObject *call_end(Call *c, PyObject *result)
{
    for (int i = 0; i < c->count; i++)
        PyBuffer_Release(&c->held[i]);
    c->count = 0;
    if (c->work) {
        PyMem_Free(c->work);
        c->work = NULL;
    }
    return result;
}

static PyObject *index_list(const Py_ssize_t *indices, Py_ssize_t count)
{
    PyObject *list = PyList_New(count);
    if (!list)
        return NULL;
    for (Py_ssize_t i = 0; i < count; i++) {
        PyObject *index = PyLong_FromSsize_t(indices[i]);
        if (!index || PyList_SetItem(list, i, index) < 0) { /* SetItem takes the reference, even failing */
            Py_DECREF(list);
            return NULL;
        }
    }
    return list;
}

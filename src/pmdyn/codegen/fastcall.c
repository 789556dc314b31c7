/* A compiled right-hand side called from Python with its checks in C: the warm path of one evaluation.
 *
 * bind(rhs, y, out, ctx, n, keep) returns a function f(t, y) of METH_FASTCALL around
 * int rhs(const double *y, double *dydt, double *ctx) and the kernel's own buffers (addresses): for the common
 * call -- a finite float time and a finite, native, contiguous float64 array of n entries -- it copies the state
 * into the kernel's buffer, calls the kernel and returns a new array of its n finite results. Anything else (a
 * list, another dtype or size, a non-finite number, a failure code of the kernel, a non-finite result) returns
 * None: the caller then takes its full checks, which word the error. `keep` (the owner of the buffers and of the
 * loaded library) is held as long as f lives. */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#define NPY_NO_DEPRECATED_API NPY_1_7_API_VERSION
#include <numpy/arrayobject.h>
#include <math.h>
#include <string.h>

typedef int (*rhs_fn)(const double *y, double *dydt, double *ctx);

typedef struct {
    rhs_fn rhs;
    double *y, *out, *ctx;
    npy_intp n;
    PyObject *keep;
} bound;

static const char NAME[] = "pmdyn.fastcall.bound";

static void release(PyObject *capsule)
{
    bound *b = (bound *)PyCapsule_GetPointer(capsule, NAME);
    if (b) {
        Py_XDECREF(b->keep);
        PyMem_Free(b);
    }
}

static int all_finite(const double *v, npy_intp n)
{
    for (npy_intp i = 0; i < n; i++)
        if (!isfinite(v[i]))
            return 0;
    return 1;
}

static PyObject *call(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    bound *b = (bound *)PyCapsule_GetPointer(self, NAME);
    if (b == NULL)
        return NULL;
    if (nargs != 2 || !PyFloat_Check(args[0]) || !isfinite(PyFloat_AS_DOUBLE(args[0])) || !PyArray_CheckExact(args[1]))
        Py_RETURN_NONE;
    PyArrayObject *a = (PyArrayObject *)args[1];
    if (PyArray_TYPE(a) != NPY_DOUBLE || PyArray_NDIM(a) != 1 || PyArray_DIM(a, 0) != b->n || !PyArray_ISCARRAY_RO(a)
        || !PyArray_ISNOTSWAPPED(a))
        Py_RETURN_NONE;
    const double *src = (const double *)PyArray_DATA(a);
    if (!all_finite(src, b->n))
        Py_RETURN_NONE;
    memcpy(b->y, src, (size_t)b->n * sizeof(double));
    if (b->rhs(b->y, b->out, b->ctx) != 0 || !all_finite(b->out, b->n))
        Py_RETURN_NONE;
    PyObject *res = PyArray_SimpleNew(1, &b->n, NPY_DOUBLE);
    if (res == NULL)
        return NULL;
    memcpy(PyArray_DATA((PyArrayObject *)res), b->out, (size_t)b->n * sizeof(double));
    return res;
}

static PyMethodDef CALL = {"checked_rhs", (PyCFunction)(void (*)(void))call, METH_FASTCALL,
                           "f(t, y): the kernel's dy/dt as a new array, or None where the full checks must decide"};

static PyObject *bind(PyObject *module, PyObject *args)
{
    unsigned long long rhs, y, out, ctx;
    Py_ssize_t n;
    PyObject *keep;
    if (!PyArg_ParseTuple(args, "KKKKnO", &rhs, &y, &out, &ctx, &n, &keep))
        return NULL;
    if (!rhs || !y || !out || !ctx || n <= 0) {
        PyErr_SetString(PyExc_ValueError, "bind needs four non-null addresses and a positive size");
        return NULL;
    }
    bound *b = (bound *)PyMem_Malloc(sizeof(bound));
    if (b == NULL)
        return PyErr_NoMemory();
    b->rhs = (rhs_fn)(uintptr_t)rhs;
    b->y = (double *)(uintptr_t)y;
    b->out = (double *)(uintptr_t)out;
    b->ctx = (double *)(uintptr_t)ctx;
    b->n = (npy_intp)n;
    Py_INCREF(keep);
    b->keep = keep;
    PyObject *capsule = PyCapsule_New(b, NAME, release);
    if (capsule == NULL) {
        Py_DECREF(keep);
        PyMem_Free(b);
        return NULL;
    }
    PyObject *f = PyCFunction_NewEx(&CALL, capsule, NULL);
    Py_DECREF(capsule);
    return f;
}

static PyMethodDef METHODS[] = {
    {"bind", bind, METH_VARARGS, "bind(rhs, y, out, ctx, n, keep): the checked call of a compiled right-hand side"},
    {NULL, NULL, 0, NULL}};

static struct PyModuleDef MODULE = {PyModuleDef_HEAD_INIT, "pmdyn_fastcall", NULL, -1, METHODS};

PyMODINIT_FUNC PyInit_pmdyn_fastcall(void)
{
    import_array();
    return PyModule_Create(&MODULE);
}

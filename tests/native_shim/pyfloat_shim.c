/* Exports pyfloat.h's static functions for tests/test_native_b2b.py. */
#include "pyfloat.h"

size_t shim_repr(double x, char *buf, size_t n) { return py_repr(x, buf, n); }

double shim_pow(double x, double y, int *overflow) { return py_pow(x, y, overflow); }

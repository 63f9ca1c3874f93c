#pragma once
// Two doubles in one SSE2 register (the GCC and clang vector extension), for the kernels that
// form rows 0 and 1 of a 3-vector, or two matrix entries, at once. Each lane does the same
// operations in the same order as the scalar code it stands for, so the results are those of
// that code to the bit. Internal to src/dynamics/.
namespace vsfc::lanes {

using V2 = double __attribute__((vector_size(16)));
using I2 = long long __attribute__((vector_size(16)));

/// p[0], p[1] (any alignment).
inline V2 load2(const double* p) {
  V2 v;
  __builtin_memcpy(&v, p, sizeof v);
  return v;
}
inline void store2(double* p, V2 v) {
  __builtin_memcpy(p, &v, sizeof v);
}

}  // namespace vsfc::lanes

#include "common/alloc_counter.hpp"

#include <Eigen/Core>
#include <atomic>
#include <cstddef>

extern "C" void* __libc_malloc(size_t);
extern "C" void* __libc_calloc(size_t, size_t);
extern "C" void* __libc_realloc(void*, size_t);

namespace {
thread_local bool g_armed = false;  // counts the arming thread only
std::atomic<long> g_allocs{0};
}  // namespace

extern "C" void* malloc(size_t n) {
  if (g_armed) ++g_allocs;
  return __libc_malloc(n);
}
extern "C" void* calloc(size_t a, size_t b) {
  if (g_armed) ++g_allocs;
  return __libc_calloc(a, b);
}
extern "C" void* realloc(void* p, size_t n) {
  if (g_armed) ++g_allocs;
  return __libc_realloc(p, n);
}

namespace vsfc::test {

long allocations_counted() {
  return g_allocs.load();
}

AllocationGuard::AllocationGuard() {
  g_allocs = 0;
#ifdef EIGEN_RUNTIME_NO_MALLOC
  Eigen::internal::set_is_malloc_allowed(false);
#endif
  g_armed = true;
}

AllocationGuard::~AllocationGuard() {
  g_armed = false;
#ifdef EIGEN_RUNTIME_NO_MALLOC
  Eigen::internal::set_is_malloc_allowed(true);
#endif
}

}  // namespace vsfc::test

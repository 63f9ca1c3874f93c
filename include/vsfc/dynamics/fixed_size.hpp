#pragma once
// Small kernels (a joint-space inertia, its Cholesky factor) with the size a compile-time constant
// for the common arms, so that their short loops unroll: f(std::integral_constant<int, N>) with
// N = n for 6 and 7 joints (or a fixed-size matrix's own size, kFixed), N = 0 (run-time size n)
// otherwise.
#include <type_traits>

namespace vsfc {

/// kFixed for an Eigen matrix type M: its compile-time row count, 0 if dynamic.
template <class M>
inline constexpr int kFixedRows = M::RowsAtCompileTime > 0 ? M::RowsAtCompileTime : 0;

template <int kFixed = 0, class F>
decltype(auto) with_fixed_size(int n, F&& f) {
  if constexpr (kFixed > 0) {
    return f(std::integral_constant<int, kFixed>{});
  } else {
    if (n == 6) return f(std::integral_constant<int, 6>{});
    if (n == 7) return f(std::integral_constant<int, 7>{});
    return f(std::integral_constant<int, 0>{});
  }
}

}  // namespace vsfc

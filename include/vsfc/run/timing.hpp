#pragma once
// Latency statistics of a real-time loop: samples go into storage reserved before the loop
// starts (no allocation per cycle while within the reservation); percentiles at the end.
#include <fmt/format.h>

#include <algorithm>
#include <array>
#include <cstdint>
#include <string>
#include <vector>

namespace vsfc {

class LatencyStats {
 public:
  void reserve(size_t n) { v_.reserve(n); }
  /// Adds one sample (ns); beyond the reservation, samples are counted but not stored.
  void add(int64_t ns) {
    ++count_;
    size_t b = 0;
    while (b + 1 < kEdgesUs.size() && ns >= kEdgesUs[b + 1] * 1000) ++b;
    ++bins_[b];
    max_ = std::max(max_, ns);
    if (v_.size() < v_.capacity()) v_.push_back(ns);
  }
  long count() const { return count_; }
  /// The histogram in fixed bins (every sample, stored or not), e.g. "<10us 812, 10-20us 31, ...".
  std::string histogram() const {
    std::string out;
    for (size_t b = 0; b < kEdgesUs.size(); ++b) {
      if (bins_[b] == 0) continue;
      const std::string range = b + 1 < kEdgesUs.size()
                                    ? fmt::format("{}-{} us", kEdgesUs[b], kEdgesUs[b + 1])
                                    : fmt::format(">= {} us", kEdgesUs[b]);
      out += fmt::format("{}{} {}", out.empty() ? "" : ", ", range, bins_[b]);
    }
    return out;
  }
  int64_t max() const { return max_; }
  /// Percentile p in [0, 100] of the stored samples (ns); 0 with no samples.
  int64_t percentile(double p) const {
    if (v_.empty()) return 0;
    std::vector<int64_t> s = v_;
    const size_t k =
        std::min(s.size() - 1, static_cast<size_t>(p / 100.0 * static_cast<double>(s.size())));
    std::nth_element(s.begin(), s.begin() + static_cast<long>(k), s.end());
    return s[k];
  }

 private:
  static constexpr std::array<int64_t, 9> kEdgesUs = {0, 10, 20, 50, 100, 200, 500, 1000, 5000};
  std::vector<int64_t> v_;
  std::array<long, 9> bins_{};
  long count_ = 0;
  int64_t max_ = 0;
};

}  // namespace vsfc

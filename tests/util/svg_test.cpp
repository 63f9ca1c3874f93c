// The SVG renderer on hostile data: every finite, huge, tiny, non-finite or degenerate series
// renders a bounded chart whose coordinates are finite numbers.
#include "vsfc/util/svg.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>

namespace vsfc {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kMax = std::numeric_limits<double>::max();

std::string render_one(std::vector<double> x, std::vector<double> y, bool points = false) {
  svg::Series s{"s", std::move(x), std::move(y)};
  s.points = points;
  svg::Chart c;
  c.title = "t";
  c.series = {s};
  c.band = std::make_pair(-0.1, 0.1);
  c.markers = {{0.5, "m"}};
  return svg::render({c});
}

void expect_finite_svg(const std::string& svg) {
  EXPECT_EQ(svg.find("nan"), std::string::npos) << svg.substr(0, 2000);
  EXPECT_EQ(svg.find("inf"), std::string::npos) << svg.substr(0, 2000);
  EXPECT_NE(svg.find("</svg>"), std::string::npos);
  EXPECT_LT(svg.size(), 200000u);
}

TEST(Svg, HugeSpansRenderWithFiniteCoordinates) {
  expect_finite_svg(render_one({0, 1}, {-1e307, 1e307}));
  expect_finite_svg(render_one({0, 1}, {-1.7e308, 1.7e308}));
  expect_finite_svg(render_one({0, 1}, {-kMax, kMax}, true));
  expect_finite_svg(render_one({-kMax, kMax}, {0, 1}));
}

TEST(Svg, DegenerateAndNonFiniteSeriesRender) {
  expect_finite_svg(render_one({}, {}));
  expect_finite_svg(render_one({1}, {2}));
  expect_finite_svg(render_one({3, 3, 3}, {1, 2, 3}));  // zero-width x range
  expect_finite_svg(render_one({0, 1, 2}, {kNaN, kInf, -kInf}));
  expect_finite_svg(render_one({kNaN, 1}, {1, kNaN}));
  expect_finite_svg(render_one({0, 1}, {1e20, 1e20 + 1e4}));  // span below the values' ulp grid
  expect_finite_svg(render_one({0, 1}, {4.9e-324, 1e-323}));  // subnormal
}

TEST(Svg, NiceTicksAreBoundedAndOrderedForAnyFiniteRange) {
  const double cases[][2] = {{0, 1},           {-kMax, kMax}, {1e20, 1e20 + 1e4}, {5, 5},
                             {1e-320, 2e-320}, {-3, -7},      {kNaN, 1},          {0, kInf}};
  for (const auto& c : cases) {
    const auto t = svg::nice_ticks(c[0], c[1], 6);
    ASSERT_FALSE(t.empty()) << c[0] << " " << c[1];
    EXPECT_LE(t.size(), 64u);
    for (size_t i = 0; i < t.size(); ++i) {
      EXPECT_TRUE(std::isfinite(t[i]));
      if (i) {
        EXPECT_GE(t[i], t[i - 1]);
      }
    }
  }
  const auto t = svg::nice_ticks(0, 1, 5);
  EXPECT_DOUBLE_EQ(t.front(), 0.0);
  EXPECT_DOUBLE_EQ(t.back(), 1.0);
  EXPECT_DOUBLE_EQ(t[1] - t[0], 0.2);
}

}  // namespace
}  // namespace vsfc

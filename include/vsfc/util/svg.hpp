#pragma once
// Minimal SVG line charts: axes with "nice" ticks, axis labels with units, a legend, optional
// shaded band and vertical markers. Several charts stack vertically in one file.
#include <optional>
#include <string>
#include <vector>

namespace vsfc::svg {

struct Series {
  std::string label;
  std::vector<double> x, y;
  std::string color = "#1f77b4";
  double width = 1.4;
  bool dashed = false;
  bool points = false;  ///< draw markers (a scatter), not a line
};

struct Chart {
  std::string title, x_label, y_label;
  std::vector<Series> series;
  std::optional<std::pair<double, double>> band;  ///< shaded y range (e.g. a settling band)
  std::string band_label;
  std::vector<std::pair<double, std::string>> markers;  ///< vertical lines at x
  std::optional<std::pair<double, double>> y_range;
  bool legend_bottom = false;  ///< legend in the lower right corner instead of the upper right
};

/// Renders the charts stacked vertically, each `height` px tall, `width` px wide.
std::string render(const std::vector<Chart>& charts, int width = 960, int height = 360);

/// "Nice" tick positions covering [lo, hi] (steps of 1, 2 or 5 times a power of ten).
std::vector<double> nice_ticks(double lo, double hi, int target = 6);

}  // namespace vsfc::svg

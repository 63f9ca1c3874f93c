#include "vsfc/util/svg.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>

namespace vsfc::svg {

namespace {
/// Axis extents are clamped here so that hi - lo and the padding never overflow (values beyond
/// are drawn at the clip edge).
constexpr double kAxisLimit = 1e300;
}  // namespace

std::vector<double> nice_ticks(double lo, double hi, int target) {
  // Any finite input gives a finite, bounded tick list: the range is clamped to what a double
  // can difference, widened to a few ulps of its magnitude, and ticks are counted by index (a
  // `v += step` loop never ends when step is below the ulp of v).
  if (!std::isfinite(lo) || !std::isfinite(hi)) lo = 0, hi = 1;
  lo = std::clamp(lo, -kAxisLimit, kAxisLimit), hi = std::clamp(hi, -kAxisLimit, kAxisLimit);
  if (lo > hi) std::swap(lo, hi);
  const double mag_lohi = std::max(std::abs(lo), std::abs(hi));
  if (hi - lo < 1e-9 * std::max(1e-300, mag_lohi) || hi - lo < 1e-300) {
    const double pad = std::max(1e-9, mag_lohi * 0.05 + 1e-9);
    lo -= pad;
    hi += pad;
  }
  const double raw = (hi - lo) / std::max(1, target);
  const double mag = std::pow(10.0, std::floor(std::log10(raw)));
  double step = mag;
  for (double m : {1.0, 2.0, 5.0, 10.0})
    if (m * mag >= raw) {
      step = m * mag;
      break;
    }
  std::vector<double> t;
  const double k0 = std::ceil(lo / step - 1e-9), k1 = std::floor(hi / step + 1e-9);
  for (double k = k0; k <= k1 && t.size() < 64; k += 1.0) {
    const double v = k * step;
    t.push_back(std::abs(v) < 1e-12 * step ? 0.0 : v);
  }
  if (t.empty()) t = {lo, hi};
  return t;
}

namespace {

std::string esc(const std::string& s) {
  std::string o;
  for (char c : s) {
    if (c == '<')
      o += "&lt;";
    else if (c == '>')
      o += "&gt;";
    else if (c == '&')
      o += "&amp;";
    else
      o += c;
  }
  return o;
}

std::string label(double v, double step) {
  const int decimals = std::max(0, static_cast<int>(-std::floor(std::log10(step) + 1e-9)));
  if (std::abs(v) >= 1e5 || (v != 0 && std::abs(v) < 1e-4)) return fmt::format("{:.2g}", v);
  return fmt::format("{:.{}f}", v, decimals);
}

}  // namespace

std::string render(const std::vector<Chart>& charts, int width, int height) {
  const int total = height * static_cast<int>(charts.size());
  std::string out = fmt::format(
      "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{}\" height=\"{}\" viewBox=\"0 0 {} {}\" "
      "font-family=\"DejaVu Sans, Arial, sans-serif\" font-size=\"13\">\n"
      "<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n",
      width, total, width, total);
  for (size_t ci = 0; ci < charts.size(); ++ci) {
    const Chart& c = charts[ci];
    const double oy = static_cast<double>(ci) * height;
    const double L = 80, R = width - 30.0, T = oy + 36, B = oy + height - 52.0;
    double xlo = kAxisLimit, xhi = -kAxisLimit, ylo = kAxisLimit, yhi = -kAxisLimit;
    for (const auto& s : c.series)
      for (size_t i = 0; i < s.x.size() && i < s.y.size(); ++i) {
        if (!std::isfinite(s.x[i]) || !std::isfinite(s.y[i])) continue;
        xlo = std::min(xlo, s.x[i]), xhi = std::max(xhi, s.x[i]);
        ylo = std::min(ylo, s.y[i]), yhi = std::max(yhi, s.y[i]);
      }
    if (xlo > xhi) xlo = 0, xhi = 1;
    if (ylo > yhi) ylo = 0, yhi = 1;
    if (c.band) ylo = std::min(ylo, c.band->first), yhi = std::max(yhi, c.band->second);
    if (c.y_range) ylo = c.y_range->first, yhi = c.y_range->second;
    // The ticks decide the axes: they widen a flat signal and keep every extent finite.
    const auto xt = nice_ticks(xlo, xhi, 10);
    xlo = std::max(-kAxisLimit, std::min(xlo, xt.front()));
    xhi = std::min(kAxisLimit, std::max(xhi, xt.back()));
    if (!(xhi - xlo > 0)) xlo = xt.front(), xhi = xt.back();
    // A flat signal gets a unit-wide axis rather than a round-off-wide one.
    ylo = std::clamp(ylo, -kAxisLimit, kAxisLimit), yhi = std::clamp(yhi, -kAxisLimit, kAxisLimit);
    if (yhi - ylo < 1e-9 * std::max(1.0, std::abs(yhi))) ylo -= 1.0, yhi += 1.0;
    const double ypad = (yhi - ylo) * 0.06;
    ylo -= ypad, yhi += ypad;
    const auto yt = nice_ticks(ylo, yhi, 6);
    ylo = std::min(ylo, yt.front()), yhi = std::max(yhi, yt.back());
    if (!(yhi - ylo > 0)) ylo = yt.front(), yhi = yt.back();
    // Pixel coordinates of values beyond the axes are clamped: the clip path hides them and
    // the SVG never carries inf or nan.
    auto X = [&](double x) {
      return std::clamp(L + (x - xlo) / (xhi - xlo) * (R - L), L - 1e4, R + 1e4);
    };
    auto Y = [&](double y) {
      return std::clamp(B - (y - ylo) / (yhi - ylo) * (B - T), T - 1e4, B + 1e4);
    };
    out += fmt::format("<text x=\"{}\" y=\"{}\" font-size=\"15\" font-weight=\"bold\">{}</text>\n",
                       L, oy + 22, esc(c.title));
    if (c.band)
      out += fmt::format(
          "<rect x=\"{:.1f}\" y=\"{:.1f}\" width=\"{:.1f}\" height=\"{:.1f}\" fill=\"#2ca02c\" "
          "fill-opacity=\"0.12\"/>\n",
          L, Y(c.band->second), R - L, Y(c.band->first) - Y(c.band->second));
    const double xstep = xt.size() > 1 ? xt[1] - xt[0] : 1,
                 ystep = yt.size() > 1 ? yt[1] - yt[0] : 1;
    for (double v : xt) {
      if (v < xlo - 1e-12 || v > xhi + 1e-12) continue;
      out += fmt::format(
          "<line x1=\"{0:.1f}\" y1=\"{1:.1f}\" x2=\"{0:.1f}\" y2=\"{2:.1f}\" stroke=\"#e5e5e5\"/>\n"
          "<text x=\"{0:.1f}\" y=\"{3:.1f}\" text-anchor=\"middle\">{4}</text>\n",
          X(v), T, B, B + 18, label(v, xstep));
    }
    for (double v : yt) {
      if (v < ylo - 1e-12 || v > yhi + 1e-12) continue;
      out += fmt::format(
          "<line x1=\"{0:.1f}\" y1=\"{1:.1f}\" x2=\"{2:.1f}\" y2=\"{1:.1f}\" stroke=\"#e5e5e5\"/>\n"
          "<text x=\"{3:.1f}\" y=\"{4:.1f}\" text-anchor=\"end\">{5}</text>\n",
          L, Y(v), R, L - 6, Y(v) + 4, label(v, ystep));
    }
    out += fmt::format(
        "<rect x=\"{}\" y=\"{}\" width=\"{}\" height=\"{}\" fill=\"none\" stroke=\"#333\"/>\n", L,
        T, R - L, B - T);
    for (const auto& [x, text] : c.markers) {
      if (x < xlo || x > xhi) continue;
      out += fmt::format(
          "<line x1=\"{0:.1f}\" y1=\"{1:.1f}\" x2=\"{0:.1f}\" y2=\"{2:.1f}\" stroke=\"#888\" "
          "stroke-dasharray=\"4 3\"/><text x=\"{3:.1f}\" y=\"{4:.1f}\" fill=\"#555\">{5}</text>\n",
          X(x), T, B, X(x) + 4, T + 14, esc(text));
    }
    out += fmt::format("<text x=\"{:.1f}\" y=\"{:.1f}\" text-anchor=\"middle\">{}</text>\n",
                       (L + R) / 2, B + 40, esc(c.x_label));
    out += fmt::format(
        "<text transform=\"translate({:.1f},{:.1f}) rotate(-90)\" "
        "text-anchor=\"middle\">{}</text>\n",
        22.0, (T + B) / 2, esc(c.y_label));
    out += fmt::format(
        "<clipPath id=\"c{0}\"><rect x=\"{1}\" y=\"{2}\" width=\"{3}\" "
        "height=\"{4}\"/></clipPath>\n",
        ci, L, T, R - L, B - T);
    for (const auto& s : c.series) {
      if (s.points) {
        for (size_t i = 0; i < s.x.size() && i < s.y.size(); ++i)
          if (std::isfinite(s.x[i]) && std::isfinite(s.y[i]))
            out += fmt::format(
                "<circle cx=\"{:.2f}\" cy=\"{:.2f}\" r=\"3.5\" fill=\"{}\" "
                "fill-opacity=\"0.8\"/>\n",
                X(s.x[i]), Y(s.y[i]), s.color);
        continue;
      }
      std::string pts;
      pts.reserve(s.x.size() * 16);
      for (size_t i = 0; i < s.x.size() && i < s.y.size(); ++i)
        if (std::isfinite(s.x[i]) && std::isfinite(s.y[i]))
          pts += fmt::format("{:.2f},{:.2f} ", X(s.x[i]), Y(s.y[i]));
      out += fmt::format(
          "<polyline clip-path=\"url(#c{})\" fill=\"none\" stroke=\"{}\" stroke-width=\"{}\"{} "
          "points=\"{}\"/>\n",
          ci, s.color, s.width, s.dashed ? " stroke-dasharray=\"6 4\"" : "", pts);
    }
    // Legend, top right.
    const double legend_h = 18.0 * static_cast<double>(c.series.size() + (c.band ? 1 : 0)) + 6;
    double ly = c.legend_bottom ? B - legend_h - 6 : T + 10;
    const double lx = R - 250;
    out += fmt::format(
        "<rect x=\"{}\" y=\"{}\" width=\"240\" height=\"{}\" fill=\"white\" fill-opacity=\"0.85\" "
        "stroke=\"#ccc\"/>\n",
        lx - 6, ly - 4, legend_h);
    for (const auto& s : c.series) {
      out += fmt::format(
          "<line x1=\"{0}\" y1=\"{1}\" x2=\"{2}\" y2=\"{1}\" stroke=\"{3}\" "
          "stroke-width=\"2.5\"{4}/>"
          "<text x=\"{5}\" y=\"{6}\">{7}</text>\n",
          lx, ly + 8, lx + 26, s.color, s.dashed ? " stroke-dasharray=\"6 4\"" : "", lx + 32,
          ly + 12, esc(s.label));
      ly += 18;
    }
    if (c.band)
      out += fmt::format(
          "<rect x=\"{}\" y=\"{}\" width=\"26\" height=\"10\" fill=\"#2ca02c\" "
          "fill-opacity=\"0.25\"/>"
          "<text x=\"{}\" y=\"{}\">{}</text>\n",
          lx, ly + 3, lx + 32, ly + 12, esc(c.band_label));
  }
  return out + "</svg>\n";
}

}  // namespace vsfc::svg

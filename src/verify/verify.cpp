#include "vsfc/verify/verify.hpp"

#include <fmt/format.h>
#include <fmt/ranges.h>
#include <nlopt.h>
#include <unistd.h>

#include <Eigen/Dense>
#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <map>
#include <memory>
#include <mutex>
#include <nlohmann/json.hpp>
#include <numeric>
#include <sstream>
#include <string_view>
#include <thread>

#include "vsfc/io/case.hpp"
#include "vsfc/sim/continuous.hpp"
#include "vsfc/util/output.hpp"

namespace vsfc {

namespace {

constexpr const char* kConditionNames[4] = {"paper_22_under_18", "generalised_22",
                                            "filippov_existence", "sarpturk_sampled"};
constexpr const char* kConditionUnits[4] = {"N/s", "N/s", "N", "N"};

/// splitmix64: a counter-based generator, so point i depends on (seed, i, d) alone.
uint64_t mix(uint64_t x) {
  x += 0x9e3779b97f4a7c15ULL;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ULL;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebULL;
  return x ^ (x >> 31);
}
double uniform01(uint64_t seed, uint64_t a, uint64_t b) {
  return static_cast<double>(mix(mix(seed * 0x100000001b3ULL + a) ^ (b * 0x9e3779b97f4a7c15ULL)) >>
                             11) *
         0x1.0p-53;
}

/// Sobol points with the Joe-Kuo direction numbers of the first dimensions.
double sobol(long i, int d, uint64_t seed) {
  // (degree s, coefficients a, initial m_1..m_s) for dimensions 2.. (dimension 1 is van der Corput)
  struct Dim {
    int s, a;
    unsigned m[4];
  };
  static const Dim dims[] = {{1, 0, {1}},       {2, 1, {1, 3}},       {3, 1, {1, 3, 1}},
                             {3, 2, {1, 1, 1}}, {4, 1, {1, 1, 3, 3}}, {4, 4, {1, 3, 5, 13}}};
  const int bits = 32;
  unsigned v[33];
  if (d == 0) {
    for (int k = 1; k <= bits; ++k) v[k] = 1u << (bits - k);
  } else {
    const Dim& D = dims[d - 1];
    for (int k = 1; k <= D.s; ++k) v[k] = D.m[k - 1] << (bits - k);
    for (int k = D.s + 1; k <= bits; ++k) {
      v[k] = v[k - D.s] ^ (v[k - D.s] >> D.s);
      for (int r = 1; r < D.s; ++r)
        if ((D.a >> (D.s - 1 - r)) & 1) v[k] ^= v[k - r];
    }
  }
  unsigned x = 0;
  unsigned long g =
      static_cast<unsigned long>(i) ^ (static_cast<unsigned long>(i) >> 1);  // Gray code
  for (int k = 1; g; ++k, g >>= 1)
    if (g & 1) x ^= v[k];
  // Seed 0: the plain sequence; otherwise a seeded digital shift (it keeps the net property).
  if (seed)
    x ^= static_cast<unsigned>(mix(seed * 0x9e3779b97f4a7c15ULL + static_cast<uint64_t>(d)) >> 32);
  return static_cast<double>(x) / 4294967296.0;
}

}  // namespace

VerifyBox verify_box(const Case& c) {
  const VerifyConfig& v = c.verify;
  VerifyBox b;
  auto add = [&](const char* name, const std::vector<double>& r, const char* key) {
    if (r.empty()) return;
    if (r.size() != 2 || !(r[0] <= r[1]))
      throw InputError(fmt::format("{}: {} = [{}] must be [min, max] with min <= max", c.where(key),
                                   key, fmt::join(r, ", ")));
    b.names.push_back(name);
    b.lo.push_back(r[0]);
    b.hi.push_back(r[1]);
  };
  add("environment.stiffness_N_per_m", v.stiffness_N_per_m, "verify.stiffness_N_per_m");
  add("environment.damping_N_s_per_m", v.damping_N_s_per_m, "verify.damping_N_s_per_m");
  add("plant.payload_mass_kg", v.payload_mass_kg, "verify.payload_mass_kg");
  add("plant.friction_scale", v.friction_scale, "verify.friction_scale");
  add("measurement.delay_s", v.delay_s, "verify.delay_s");
  if (!v.delay_s.empty()) {
    // The box's largest delay must be a delay the sensor chain can hold: checked here, before
    // any sample, not as every sample's failure.
    const ControllerParams p = controller_params(c);
    const double Ts = p.T_P() * p.sample_every;
    const double hi = Ts * std::round(v.delay_s[1] / Ts);
    if (!std::isfinite(hi) || hi / Ts > static_cast<double>(kMaxDelaySamples))
      throw InputError(fmt::format(
          "{}: verify.delay_s = [{}, {}] s reaches {} sensor samples of {} s; allowed: up to {} "
          "samples ({} s)",
          c.where("verify.delay_s"), format_number(v.delay_s[0]), format_number(v.delay_s[1]),
          format_number(v.delay_s[1] / Ts), format_number(Ts), kMaxDelaySamples,
          format_number(Ts * static_cast<double>(kMaxDelaySamples))));
  }
  return b;
}

long method_size(const std::string& method, long N, int d) {
  if (method == "corners") return 1L << d;
  if (method == "grid") {
    const long k = std::max(
        1L, static_cast<long>(std::floor(std::pow(static_cast<double>(N), 1.0 / d) + 1e-9)));
    long n = 1;
    for (int i = 0; i < d; ++i) n *= k;
    return n;
  }
  return N;
}

std::vector<double> unit_point(const std::string& method, uint64_t seed, long N, long i, int d) {
  std::vector<double> u(static_cast<size_t>(d));
  if (method == "corners") {
    for (int j = 0; j < d; ++j) u[static_cast<size_t>(j)] = (i >> j) & 1 ? 1.0 : 0.0;
  } else if (method == "grid") {
    const long k = std::max(
        1L, static_cast<long>(std::floor(std::pow(static_cast<double>(N), 1.0 / d) + 1e-9)));
    long r = i;
    for (int j = 0; j < d; ++j) {
      u[static_cast<size_t>(j)] =
          k == 1 ? 0.5 : static_cast<double>(r % k) / static_cast<double>(k - 1);
      r /= k;
    }
  } else if (method == "sobol") {
    for (int j = 0; j < d; ++j)
      u[static_cast<size_t>(j)] = sobol(i + 1, j, seed);  // skip the origin
  } else if (method == "lhs") {
    // Stratum of point i in dimension j: a seeded permutation of 0..N-1 (Fisher-Yates driven by
    // the counter-based generator, so it is the same for every i and every shard).
    for (int j = 0; j < d; ++j) {
      std::vector<long> perm(static_cast<size_t>(N));
      std::iota(perm.begin(), perm.end(), 0L);
      for (long a = N - 1; a > 0; --a) {
        const long b = static_cast<long>(
            uniform01(seed, static_cast<uint64_t>(j) * 1000003u + 17u, static_cast<uint64_t>(a)) *
            static_cast<double>(a + 1));
        std::swap(perm[static_cast<size_t>(a)], perm[static_cast<size_t>(std::min(b, a))]);
      }
      const double jitter =
          uniform01(seed, static_cast<uint64_t>(j) + 7919u, static_cast<uint64_t>(i));
      u[static_cast<size_t>(j)] =
          (static_cast<double>(perm[static_cast<size_t>(i)]) + jitter) / static_cast<double>(N);
    }
  } else {
    for (int j = 0; j < d; ++j)
      u[static_cast<size_t>(j)] =
          uniform01(seed, static_cast<uint64_t>(j) + 31u, static_cast<uint64_t>(i));
  }
  return u;
}

Case sample_case(const Case& base, const VerifyBox& box, const std::vector<double>& u, long i,
                 std::vector<double>& values) {
  Case c = base;
  values.resize(static_cast<size_t>(box.dims()));
  for (int j = 0; j < box.dims(); ++j) {
    const double v = box.lo[static_cast<size_t>(j)] +
                     u[static_cast<size_t>(j)] *
                         (box.hi[static_cast<size_t>(j)] - box.lo[static_cast<size_t>(j)]);
    values[static_cast<size_t>(j)] = v;
    const std::string& n = box.names[static_cast<size_t>(j)];
    if (n == "environment.stiffness_N_per_m") c.environment.stiffness_N_per_m = v;
    if (n == "environment.damping_N_s_per_m") c.environment.damping_N_s_per_m = v;
    if (n == "plant.payload_mass_kg") c.plant.payload_mass_kg = v;
    if (n == "plant.friction_scale") c.plant.friction_scale = v;
    if (n == "measurement.delay_s") {
      // A whole number of sensor samples (the delay of a real sensor chain is).
      const ControllerParams p = controller_params(base);
      const double Ts = p.T_P() * p.sample_every;
      c.measurement.delay_s = Ts * std::round(v / Ts);
      values[static_cast<size_t>(j)] = c.measurement.delay_s;
    }
  }
  if (base.verify.vary_noise_seed) c.measurement.noise_seed = base.measurement.noise_seed + i;
  return c;
}

double loop_stiffness(const Case& c) {
  const double Ke = c.environment.stiffness_N_per_m;
  if (c.tool.sensor != "compliant") return Ke;
  const double ks = c.tool.sensor_stiffness_N_per_m;
  return ks * Ke / (ks + Ke);
}

double matched_surface_gain(const Case& c) {
  const ControllerParams p = controller_params(c);
  return p.K_i[2] * (loop_stiffness(c) * p.T[2] - c.environment.damping_N_s_per_m);
}

namespace {

// Condition 4 (Sarpturk) and the quasi-sliding bands, per force axis on consecutive force ticks,
// and the share of force ticks after the step with V' <= 0. Needs only h, t and V' of the rows.
void sampled_conditions(const Case& c, const ControllerParams& p,
                        const std::vector<TrajectoryRow>& rows, double reduced_band,
                        SampleResult& out) {
  const int z = 2;
  const double De = c.environment.damping_N_s_per_m;
  auto update = [](ConditionResult& r, double m, double t) {
    ++r.evaluated;
    if (m < r.min_margin) r.min_margin = m, r.at_s = t;
    if (!(m > 0)) r.holds = false;
  };
  const TrajectoryRow* prev = nullptr;
  const double t_step = c.reference.segment.empty() ? 0.0 : c.reference.segment[0].start_s;
  const double t_reach = t_step + out.metrics.reaching_time_s.value_or(kInf);
  long ticks_after_step = 0, vdot_nonpos = 0;
  // The band outside which |h| must fall: the largest one-step change of h under the sign law,
  // from the reduced loop (reduced_band: the certificate's, with the inner loop, when it applies
  // to the case, else NaN; then its perfect-tracking form (mu + |nu|) u0,
  // mu = K_i K T_F + c T (1 - a), nu = c T (1 - a), c = (K_i D_e + K_s) / T - K_i K with K the
  // stiffness the loop sees; about b u0 T_F).
  Vec3 bands = Vec3::Zero();
  for (int j = 0; j < 3; ++j) {
    const double K = j == z ? loop_stiffness(c) : 0.0, D = j == z ? De : 0.0;
    const double a = std::exp(-p.T_F / p.T[j]);
    const double cc = (p.K_i[j] * D + p.K_s[j]) / p.T[j] - p.K_i[j] * K;
    const double nu = cc * p.T[j] * (1 - a), mu = p.K_i[j] * K * p.T_F + nu;
    bands[j] = (mu + std::abs(nu)) * p.u0[j];
  }
  if (std::isfinite(reduced_band)) bands[z] = reduced_band;
  for (const auto& row : rows) {
    if (!row.force_tick) continue;
    if (row.t > t_step) {
      ++ticks_after_step;
      if (row.V_dot <= 0) ++vdot_nonpos;
    }
    if (prev)
      for (int j = 0; j < 3; ++j) {
        if (!p.force_axis[static_cast<size_t>(j)]) continue;
        const double band = bands[j];
        if (j == z) out.band_predicted_N = band;
        if (std::abs(prev->h[j]) > band)
          update(out.conditions[3], std::abs(prev->h[j]) - std::abs(row.h[j]), row.t);
        if (row.t > t_reach && j == z)
          out.band_measured_N = std::max(out.band_measured_N, std::abs(row.h[j]));
      }
    prev = &row;
  }
  out.share_Vdot_nonpos =
      ticks_after_step ? static_cast<double>(vdot_nonpos) / ticks_after_step : 1.0;
}

}  // namespace

SampleResult failed_sample(long index, const std::vector<double>& values,
                           const std::string& error) {
  SampleResult r;
  r.index = index;
  r.values = values;
  r.error = error;
  r.pass = false;
  for (auto& cond : r.conditions) cond.holds = false, cond.min_margin = -kInf;
  for (auto& it : r.spec) it.pass = false;
  return r;
}

std::array<SpecItem, kSpecItems> evaluate_spec(const Case& c, const Summary& s) {
  std::array<SpecItem, kSpecItems> out;
  const SpecConfig& sp = c.spec;
  auto set = [&](int i, double value, double limit) {
    out[static_cast<size_t>(i)] = SpecItem{value <= limit, value, limit};
  };
  set(0, s.settling_time_s ? *s.settling_time_s : kInf, sp.settling_deadline_s);
  set(1, s.overshoot_pct, sp.overshoot_pct_max);
  const double band = s.steady_band_N;  // the steady window belongs to the last step
  set(2, std::abs(s.steady_state_error_N),
      sp.steady_error_N_max > 0 ? sp.steady_error_N_max : band);
  set(3, s.steady_ripple_pp_N, sp.ripple_pp_N_max > 0 ? sp.ripple_pp_N_max : 2 * band);
  set(4, static_cast<double>(s.contact_lost_rows), sp.allow_contact_loss ? kInf : 0.0);
  set(5, static_cast<double>(s.torque_saturated_ticks), sp.allow_torque_saturation ? kInf : 0.0);
  set(6, static_cast<double>(s.joint_limit_rows), sp.allow_joint_limit_excursion ? kInf : 0.0);
  return out;
}

namespace {

void update_condition(ConditionResult& r, double m, double t) {
  ++r.evaluated;
  if (m < r.min_margin) r.min_margin = m, r.at_s = t;
  if (!(m > 0)) r.holds = false;
}

/// Conditions 1 ((22) under (18)) and 2 ((22')) at every force tick with known e', e'', on the
/// contact axis; also condition 1 in the paper's convention and the sample's margin scales.
void continuous_conditions(const Case& c, const ControllerParams& p,
                           const std::vector<TrajectoryRow>& rows, double Ks18, SampleResult& out) {
  const int z = 2;  // the contact axis
  const double Ki = p.K_i[z], Ks = p.K_s[z], T = p.T[z], u0 = p.u0[z];
  // The stiffness the loop sees: K_e with a rigid sensor, the series stiffness of sensor and
  // environment with a compliant one.
  const double De = c.environment.damping_N_s_per_m, Ke = loop_stiffness(c);
  out.Ks18 = Ks18;
  const double b = (Ki * De + Ks) / T, b18 = (Ki * De + out.Ks18) / T;
  out.scale_N_s = u0 * b;
  out.scale_N = u0;
  const double Kv = 1.0 / T;
  for (const auto& row : rows) {
    if (!row.force_tick || !std::isfinite(row.e_dot[z])) continue;
    const double dist = std::abs(De * row.e_ddot[z] + Ke * row.e_dot[z]);
    update_condition(out.conditions[0], u0 * b18 - dist, row.t);
    out.paper_margin_paper_units =
        std::min(out.paper_margin_paper_units, Ki * Kv * u0 - dist / (De + out.Ks18 / Ki));
    update_condition(out.conditions[1], u0 * std::min(Ki * Ke, 2 * b - Ki * Ke) - dist, row.t);
  }
}

/// Condition 3: Filippov's test at the recorded states after reaching (t > t_reach), on the
/// analysis model of the same plant (its own plant and controller objects, the controller on
/// `nominal`), all force axes; and the share of those ticks inside the existence region.
void existence_condition(const Case& c, const ControllerParams& p, const RobotModel& nominal,
                         const std::vector<TrajectoryRow>& rows, double t_reach,
                         SampleResult& out) {
  Case ca = c;
  ca.measurement.filter = "digital";
  Plant plant(plant_description(ca), plant_params(ca));
  HybridController ctl(nominal, p);
  ContinuousModel model(plant, ctl);
  const TrajectoryRow& r0 = rows.front();
  ctl.reset(ideal_input(plant, r0.y.data()));
  Eigen::VectorXd x(model.size());
  long post = 0, inside = 0;
  for (const auto& row : rows) {
    if (!row.force_tick || row.t <= t_reach || row.y.size() != plant.state_size()) continue;
    x.head(plant.state_size()) = row.y;
    x.segment<3>(plant.state_size()) = row.w;
    x.segment<3>(plant.state_size() + 3) = row.X_f;
    x.segment<3>(plant.state_size() + 6) = row.f_filt;
    if (plant.in_contact() != row.contact)
      plant.set_contact(row.contact, x.head(plant.state_size()));
    Vec3 zeq, hp, hm;
    model.existence(row.t, x.data(), zeq, hp, hm);
    double m = kInf;
    for (int j = 0; j < 3; ++j) {
      if (!p.force_axis[static_cast<size_t>(j)]) continue;
      m = std::min(m, p.u0[j] - std::abs(zeq[j]));
      if (!(hp[j] < 0 && hm[j] > 0))
        m = std::min(m, -std::min(std::abs(hp[j]), std::abs(hm[j])) * p.T_F);
    }
    update_condition(out.conditions[2], m, row.t);
    ++post;
    if (m > 0) ++inside;
  }
  out.share_existence = post ? static_cast<double>(inside) / post : 0.0;
  if (!post) out.conditions[2].holds = false;  // it never reached the surface
}

}  // namespace

SampleResult evaluate_sample(const Case& c0, long index, const std::vector<double>& values,
                             double Ks18, const Certificate* cert, SampleDepth depth) {
  SampleResult out;
  out.index = index;
  out.values = values;
  out.noise_seed = c0.measurement.noise_seed;
  // Long enough to decide the spec (the last step's deadline and the steady window after it).
  Case c = c0;
  c.simulate.duration_s = spec_duration_s(c0);
  c.simulate.output_period_s = 0;  // every position tick: the conditions need every force tick
  const ControllerParams p = controller_params(c);
  SimulationResult sim;
  try {
    sim = simulate(c);
  } catch (const RuntimeFailure& e) {
    SampleResult f = failed_sample(index, values, e.what());
    f.noise_seed = out.noise_seed;
    return f;
  }
  out.metrics = sim.summary;
  continuous_conditions(c, p, sim.rows, Ks18, out);
  // The controller's nominal model, built once for the analyses after the simulation (the
  // reduced loop's task-space mass and the analysis controller of condition 3).
  const RobotModel nominal(nominal_description(c));
  sampled_conditions(c, p, sim.rows, reduced_band_N(c, nominal), out);
  const double t_reach = (c.reference.segment.empty() ? 0.0 : c.reference.segment[0].start_s) +
                         out.metrics.reaching_time_s.value_or(kInf);
  // Filippov's test needs the continuous analysis model, which is the torque loop: with a
  // joint-position interface it is not evaluated (its count stays 0 and the report says so).
  if (c.robot.interface != "joint_position" && depth == SampleDepth::kReport)
    existence_condition(c, p, nominal, sim.rows, t_reach, out);
  // Pass: the sampled sliding condition of the controller that runs (4: Sarpturk), the spec, and
  // no contradiction of a certified bound. Conditions 1-3 ((22) under (18), (22') and Filippov's
  // existence test) are continuous-time conditions of an ideal sliding mode, which a sampled loop
  // does not have (docs/verification.md): reported, not decisive.
  out.pass = out.conditions[3].holds;
  out.spec = evaluate_spec(c, out.metrics);
  for (const auto& it : out.spec) out.pass = out.pass && it.pass;
  if (cert && cert->applies) {
    const std::vector<std::string> bad = certificate_contradictions(*cert, c, sim.rows);
    for (const auto& b : bad) out.contradictions += (out.contradictions.empty() ? "" : "; ") + b;
    if (!bad.empty()) out.pass = false;
  }
  return out;
}

// ---------------------------------------------------------------------------------------------
// CSV rows and reports

namespace {

std::string num(double v) {
  return fmt::format("{:.17g}", v);
}

std::string csv_header(const VerifyBox& box) {
  std::string h = "index";
  for (const auto& n : box.names) h += fmt::format(",{}", n);
  h += ",noise_seed,pass";
  for (const char* n : kConditionNames) h += fmt::format(",{0}_holds,{0}_min_margin,{0}_at_s", n);
  h += ",paper_22_margin_paper_units_m_s2,Ks18,settling_time_s,overshoot_pct,steady_ripple_pp_N,"
       "steady_state_error_N,reaching_time_s,share_existence,share_Vdot_nonpos,band_measured_N,"
       "band_predicted_N,scale_N_s,scale_N,final_error_N,band_N";
  for (int i = 0; i < kSpecItems; ++i)
    h += fmt::format(",spec_{0}_pass,spec_{0}_{1},spec_{0}_limit", kSpecNames[i], kSpecUnits[i]);
  h += ",normalised_margin,contradictions,error\n";
  return h;
}

std::string csv_row(const SampleResult& r) {
  std::string s = fmt::format("{}", r.index);
  for (double v : r.values) s += fmt::format(",{}", num(v));  // (GCC 12 -Wrestrict on "," + str)
  s += fmt::format(",{},{}", r.noise_seed, r.pass ? 1 : 0);
  for (const auto& k : r.conditions)
    s += fmt::format(",{},{},{}", k.holds ? 1 : 0, num(k.min_margin), num(k.at_s));
  const auto& m = r.metrics;
  s += fmt::format(",{},{},{},{},{},{},{},{},{},{},{},{},{}", num(r.paper_margin_paper_units),
                   num(r.Ks18), m.settling_time_s ? num(*m.settling_time_s) : "",
                   num(m.overshoot_pct), num(m.steady_ripple_pp_N), num(m.steady_state_error_N),
                   m.reaching_time_s ? num(*m.reaching_time_s) : "", num(r.share_existence),
                   num(r.share_Vdot_nonpos), num(r.band_measured_N), num(r.band_predicted_N),
                   num(r.scale_N_s), num(r.scale_N));
  // The normalised margin of a sample that never settles needs these two: without them a merge
  // or a resume would rank the worst sample differently from the run.
  s += fmt::format(",{},{}", num(m.final_error_N), num(m.band_N));
  for (const auto& it : r.spec)
    s += fmt::format(",{},{},{}", it.pass ? 1 : 0, num(it.value), num(it.limit));
  s += fmt::format(",{},\"{}\",\"{}\"\n", num(normalised_margin(r)), r.contradictions, r.error);
  return s;
}

std::vector<std::string> split_csv(const std::string& line) {
  std::vector<std::string> out;
  std::string cur;
  bool q = false;
  for (char ch : line) {
    if (ch == '"')
      q = !q;
    else if (ch == ',' && !q)
      out.push_back(cur), cur.clear();
    else
      cur += ch;
  }
  out.push_back(cur);
  return out;
}

/// Strict field readers: a row is whole or it is refused (a merge or a resume must never count a
/// truncated or garbled row).
double field_number(const std::string& s, const char* col) {
  char* end = nullptr;
  const double v = std::strtod(s.c_str(), &end);
  if (s.empty() || end != s.c_str() + s.size())
    throw std::invalid_argument(fmt::format("column {} = '{}' is not a number", col, s));
  return v;
}
long field_integer(const std::string& s, const char* col) {
  char* end = nullptr;
  const long long v = std::strtoll(s.c_str(), &end, 10);
  if (s.empty() || end != s.c_str() + s.size())
    throw std::invalid_argument(fmt::format("column {} = '{}' is not a whole number", col, s));
  return static_cast<long>(v);
}
bool field_bool(const std::string& s, const char* col) {
  if (s != "0" && s != "1")
    throw std::invalid_argument(fmt::format("column {} = '{}' is not 0 or 1", col, s));
  return s == "1";
}

/// A row with exactly the header's fields (the caller checks the count), every field readable.
SampleResult parse_row(const std::vector<std::string>& f, int dims) {
  SampleResult r;
  size_t k = 0;
  auto d = [&](const char* col) { return field_number(f.at(k++), col); };
  auto opt = [&](const char* col) -> std::optional<double> {
    const std::string& s = f.at(k++);
    if (s.empty()) return std::nullopt;
    return field_number(s, col);
  };
  auto b = [&](const char* col) { return field_bool(f.at(k++), col); };
  r.index = field_integer(f.at(k++), "index");
  for (int j = 0; j < dims; ++j) {
    // A box value is a point of the environment box: finite, or the row was edited.
    r.values.push_back(d("(box value)"));
    if (!std::isfinite(r.values.back()))
      throw std::invalid_argument(
          fmt::format("box value {} = '{}' is not a finite number", j + 1, f.at(k - 1)));
  }
  r.noise_seed = field_integer(f.at(k++), "noise_seed");
  r.pass = b("pass");
  for (auto& c : r.conditions) {
    c.holds = b("(condition)_holds");
    c.min_margin = d("(condition)_min_margin");
    c.at_s = d("(condition)_at_s");
  }
  r.paper_margin_paper_units = d("paper_22_margin_paper_units_m_s2");
  r.Ks18 = d("Ks18");
  r.metrics.settling_time_s = opt("settling_time_s");
  r.metrics.overshoot_pct = d("overshoot_pct");
  r.metrics.steady_ripple_pp_N = d("steady_ripple_pp_N");
  r.metrics.steady_state_error_N = d("steady_state_error_N");
  r.metrics.reaching_time_s = opt("reaching_time_s");
  r.share_existence = d("share_existence");
  r.share_Vdot_nonpos = d("share_Vdot_nonpos");
  r.band_measured_N = d("band_measured_N");
  r.band_predicted_N = d("band_predicted_N");
  r.scale_N_s = d("scale_N_s");
  r.scale_N = d("scale_N");
  r.metrics.final_error_N = d("final_error_N");
  r.metrics.band_N = d("band_N");
  for (auto& it : r.spec) {
    it.pass = b("spec_(item)_pass");
    it.value = d("spec_(item)_value");
    it.limit = d("spec_(item)_limit");
  }
  (void)d("normalised_margin");  // recomputed from the fields above
  r.contradictions = f.at(k++);
  r.error = f.at(k++);
  if (k != f.size()) throw std::invalid_argument("extra fields");
  return r;
}

/// Folds one sample into the report (the same function for a run and for a merge).
void accumulate(SweepReport& rep, const SampleResult& r) {
  ++rep.samples;
  rep.paper_margin_paper_units = std::min(rep.paper_margin_paper_units, r.paper_margin_paper_units);
  rep.Ks18 = r.Ks18;
  (r.pass ? rep.passed : rep.failed) += 1;
  if (rep.worst_settling_s) {
    if (!r.error.empty() || !r.metrics.settling_time_s)
      rep.worst_settling_s.reset();
    else
      rep.worst_settling_s = std::max(*rep.worst_settling_s, *r.metrics.settling_time_s);
  }
  rep.worst_overshoot_pct = std::max(rep.worst_overshoot_pct, r.metrics.overshoot_pct);
  auto note = [&](ItemStats& st, bool failed, double v, bool larger_is_worse) {
    if (failed) ++st.failed;
    const bool worse = std::isnan(st.worst) || (larger_is_worse ? v > st.worst : v < st.worst) ||
                       (v == st.worst && r.index < st.worst_index);
    if (!std::isnan(v) && worse) st.worst = v, st.worst_index = r.index, st.worst_values = r.values;
  };
  for (int i = 0; i < 4; ++i) {
    auto& agg = rep.conditions[static_cast<size_t>(i)];
    const auto& k = r.conditions[static_cast<size_t>(i)];
    agg.holds = agg.holds && k.holds;
    agg.evaluated += k.evaluated;
    if (k.min_margin < agg.min_margin) agg.min_margin = k.min_margin, agg.at_s = k.at_s;
    note(rep.condition_stats[static_cast<size_t>(i)], !k.holds, k.min_margin, false);
  }
  for (int i = 0; i < kSpecItems; ++i) {
    const SpecItem& it = r.spec[static_cast<size_t>(i)];
    if (!r.error.empty()) {
      ++rep.spec_stats[static_cast<size_t>(i)].failed;
      continue;
    }
    note(rep.spec_stats[static_cast<size_t>(i)], !it.pass, it.value, true);
    rep.spec_limits[static_cast<size_t>(i)] = it.limit;
  }
  if (!r.contradictions.empty()) {
    ++rep.contradicted;
    if (rep.first_contradiction.empty())
      rep.first_contradiction = fmt::format("sample #{}: {}", r.index, r.contradictions);
  }
  const double m = normalised_margin(r);
  if (!rep.worst || m < normalised_margin(*rep.worst) ||
      (m == normalised_margin(*rep.worst) && r.index < rep.worst->index))
    rep.worst = r;
}

nlohmann::json finite_or_null(double v) {
  return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json();
}

nlohmann::json certificate_json(const std::optional<Certificate>& c) {
  if (!c) return nullptr;
  nlohmann::json st = nlohmann::json::array(), steps = nlohmann::json::array();
  for (const auto& s : c->statements)
    st.push_back({{"name", s.name},
                  {"unit", s.unit},
                  {"bound", finite_or_null(s.bound)},
                  {"limit", finite_or_null(s.limit)},
                  {"proven", s.proven},
                  {"worst_at", {{"K_e_N_per_m", s.at_Ke}, {"D_e_N_s_per_m", s.at_De}}},
                  {"text", s.text}});
  for (const auto& b : c->steps)
    steps.push_back({{"t_step_s", b.t_step_s},
                     {"t_next_s", finite_or_null(b.t_next_s)},
                     {"size_N", b.size_N},
                     {"target_N", b.target_N},
                     {"band_N", b.band_N},
                     {"reaching_s", finite_or_null(b.reaching_s)},
                     {"steady_from_s", finite_or_null(b.steady_from_s)},
                     {"steady_bound_N", finite_or_null(b.steady_bound_N)},
                     {"settling_s", finite_or_null(b.settling_s)},
                     {"overshoot_pct", finite_or_null(b.overshoot_pct)},
                     {"min_force_N", finite_or_null(b.min_force_N)}});
  return {{"applies", c->applies},
          {"not_applicable", c->not_applicable},
          {"certified", c->certified},
          {"kind", "proven at every point of a grid over the K_e x D_e box"},
          {"grid", c->grid},
          {"refinement_change", c->refinement_change},
          {"band_h_N", c->band_h_N},
          {"force_error_N", finite_or_null(c->force_error_N)},
          {"w_bound_N", c->w_bound_N},
          {"task_mass_kg", c->task_mass_kg},
          {"assumptions", c->assumptions},
          {"statements", st},
          {"steps", steps}};
}

double json_num(const nlohmann::json& j, double if_null) {
  return j.is_null() ? if_null : j.get<double>();
}

std::optional<Certificate> certificate_from(const nlohmann::json& j) {
  if (j.is_null()) return std::nullopt;
  Certificate c;
  c.applies = j.at("applies");
  c.not_applicable = j.at("not_applicable").get<std::vector<std::string>>();
  c.certified = j.at("certified");
  c.grid = j.at("grid");
  c.refinement_change = j.at("refinement_change");
  c.band_h_N = j.at("band_h_N");
  c.force_error_N = json_num(j.at("force_error_N"), kInf);
  c.w_bound_N = j.at("w_bound_N");
  c.task_mass_kg = j.at("task_mass_kg");
  c.assumptions = j.at("assumptions").get<std::vector<std::string>>();
  for (const auto& s : j.at("statements")) {
    CertStatement st;
    st.name = s.at("name"), st.unit = s.at("unit"), st.text = s.at("text");
    st.bound = json_num(s.at("bound"), kInf);
    st.limit = json_num(s.at("limit"), kNaN);
    st.proven = s.at("proven");
    st.at_Ke = s.at("worst_at").at("K_e_N_per_m"), st.at_De = s.at("worst_at").at("D_e_N_s_per_m");
    c.statements.push_back(st);
  }
  for (const auto& s : j.at("steps")) {
    CertStepBounds b;
    b.t_step_s = s.at("t_step_s"), b.size_N = s.at("size_N"), b.target_N = s.at("target_N");
    b.band_N = s.at("band_N");
    b.t_next_s = json_num(s.at("t_next_s"), kInf);
    b.reaching_s = json_num(s.at("reaching_s"), kInf);
    b.steady_from_s = json_num(s.at("steady_from_s"), kInf);
    b.steady_bound_N = json_num(s.at("steady_bound_N"), kInf);
    b.settling_s = json_num(s.at("settling_s"), kInf);
    b.overshoot_pct = json_num(s.at("overshoot_pct"), kInf);
    b.min_force_N = json_num(s.at("min_force_N"), -kInf);
    c.steps.push_back(b);
  }
  return c;
}

}  // namespace

bool SweepReport::ok() const {
  return failed == 0 && samples > 0 && !search_failed && contradicted == 0 &&
         (!certificate || certificate->certified);
}

std::string SweepReport::replay(const std::vector<double>& values) const {
  if (replay_prefix.empty()) return "";
  std::string cmd = replay_prefix;
  for (size_t j = 0; j < box_names.size() && j < values.size(); ++j)
    cmd += fmt::format(" --set {}={}", box_names[j], values[j]);
  return cmd;
}

SampleResult analyze_trajectory(const Case& c, std::vector<TrajectoryRow> rows) {
  SampleResult out;
  out.noise_seed = c.measurement.noise_seed;
  const ControllerParams p = controller_params(c);
  const double TP = p.T_P();
  for (auto& r : rows) r.force_tick = std::lround(r.t / TP) % p.divider == 0;
  out.metrics = metrics(c, rows);
  out.scale_N_s = p.u0[2] * (p.K_i[2] * c.environment.damping_N_s_per_m + p.K_s[2]) / p.T[2];
  out.scale_N = p.u0[2];
  for (int i : {0, 1, 2}) out.conditions[static_cast<size_t>(i)].holds = false;
  sampled_conditions(c, p, rows, reduced_band_N(c), out);
  out.spec = evaluate_spec(c, out.metrics);
  out.pass = out.conditions[3].holds;
  for (const auto& it : out.spec) out.pass = out.pass && it.pass;
  return out;
}

double conditions_margin(const SampleResult& r) {
  const double scale[4] = {r.scale_N_s, r.scale_N_s, r.scale_N, std::max(1e-9, r.band_predicted_N)};
  double m = kInf;
  m = std::min(m, r.conditions[3].min_margin / scale[3]);  // condition 4 decides
  if (!r.contradictions.empty()) m = std::min(m, -1.0);
  return r.error.empty() ? m : std::min(m, -1.0);
}

double spec_margin(const SampleResult& r, bool settling) {
  double m = kInf;
  if (!r.error.empty()) return -1.0;
  for (int i = settling ? 0 : 1; i < kSpecItems; ++i) {
    const SpecItem& it = r.spec[static_cast<size_t>(i)];
    if (!std::isfinite(it.limit)) continue;
    if (i == 0 && !std::isfinite(it.value)) {  // never settles: by how far it misses the band
      m = std::min(m, -1.0 - r.metrics.final_error_N / std::max(1e-12, r.metrics.band_N));
      continue;
    }
    const double lim = std::max(it.limit, 1e-12);
    m = std::min(m, i >= 4 ? (it.value > 0 ? -it.value : 1.0) : (it.limit - it.value) / lim);
  }
  return m;
}

double normalised_margin(const SampleResult& r) {
  return std::min(conditions_margin(r), spec_margin(r, true));
}

namespace {

/// FNV-1a, 64 bits: tells a shard or a resume file of another configuration from this one (it
/// catches mistakes, it is no defence against a forged file).
std::string fnv1a_hex(const std::string& text) {
  uint64_t h = 0xcbf29ce484222325ULL;
  for (const unsigned char ch : text) h = (h ^ ch) * 0x100000001b3ULL;
  return fmt::format("{:016x}", h);
}

constexpr std::string_view kMetaPrefix = "# vsfc verify: ";
constexpr std::string_view kShardPrefix = "# shard: ";
constexpr std::string_view kCertPrefix = "# certificate: ";
constexpr std::string_view kReplayPrefix = "# replay: ";
constexpr std::string_view kInterruptedPrefix = "# interrupted: ";

bool starts_with(const std::string& s, std::string_view p) {
  return s.compare(0, p.size(), p) == 0;
}

std::string certified_text(const std::optional<Certificate>& c) {
  return c ? (c->certified ? "true" : "false") : "null";
}

std::string meta_line(const SweepReport& rep, long N) {
  return fmt::format("{}method={} seed={} samples={} certified={} config={}\n", kMetaPrefix,
                     rep.method, rep.seed, N, certified_text(rep.certificate), rep.config);
}

/// The preamble of a sweep's CSV: a shard's names its K/N on a line of its own, which a merge
/// drops, so that the merged file is the unsharded run's byte for byte.
std::string csv_preamble(const SweepReport& rep, long N, const VerifyBox& box, long k, long n) {
  std::string s = meta_line(rep, N);
  if (n > 1) s += fmt::format("{}{}/{}\n", kShardPrefix, k, n);
  s += fmt::format("{}{}\n", kCertPrefix, certificate_json(rep.certificate).dump());
  s += fmt::format("{}{}\n", kReplayPrefix, nlohmann::json(rep.replay_prefix).dump());
  return s + csv_header(box);
}

/// Quotes and line ends inside the two text fields would break the row apart.
void clean_texts(SampleResult& r) {
  for (std::string* t : {&r.contradictions, &r.error})
    for (char& ch : *t) {
      if (ch == '"') ch = '\'';
      if (ch == '\n' || ch == '\r') ch = ' ';
    }
}

/// One verify CSV (a shard, a partial file, a whole run), read line by line and checked: the
/// preamble, then whole rows of this shard's indices in increasing order, then (a partial file
/// only) the trailer line that says it was interrupted.
class SweepCsv {
 public:
  SweepCsv(const std::string& path, std::string what) : path(path), what(std::move(what)) {
    in_.open(path, std::ios::binary);
    if (!in_) throw InputError(fmt::format("{} {}: cannot open", this->what, path));
    std::string l;
    if (!getline(l) || !starts_with(l, kMetaPrefix))
      fail("not a vsfc verify CSV (its first line is not '# vsfc verify: ...')");
    std::map<std::string, std::string> kv;
    std::stringstream ss(l.substr(kMetaPrefix.size()));
    for (std::string tok; ss >> tok;)
      if (const size_t eq = tok.find('='); eq != std::string::npos)
        kv[tok.substr(0, eq)] = tok.substr(eq + 1);
    for (const char* key : {"method", "seed", "samples", "certified", "config"})
      if (!kv.count(key))
        fail(
            fmt::format("its first line has no {}= (written by an older vsfc? run it again)", key));
    method = kv["method"], certified = kv["certified"], config = kv["config"];
    try {
      seed = std::stoull(kv["seed"]);
      samples = std::stol(kv["samples"]);
    } catch (const std::exception&) {
      fail("its first line has an unreadable seed= or samples=");
    }
    if (!getline(l)) fail("ends after its first line");
    if (starts_with(l, kShardPrefix)) {
      const std::string kn = l.substr(kShardPrefix.size());
      const size_t slash = kn.find('/');
      try {
        shard_k = std::stol(kn.substr(0, slash));
        shard_n = std::stol(kn.substr(slash + 1));
      } catch (const std::exception&) {
        fail(fmt::format("unreadable shard line '{}'", l));
      }
      if (slash == std::string::npos || shard_n < 1 || shard_k < 1 || shard_k > shard_n)
        fail(fmt::format("unreadable shard line '{}'", l));
      if (!getline(l)) fail("ends in its preamble");
    }
    if (!starts_with(l, kCertPrefix)) fail("missing the '# certificate:' line");
    cert_line = l;
    if (!getline(l) || !starts_with(l, kReplayPrefix)) fail("missing the '# replay:' line");
    replay_line = l;
    if (!getline(header)) fail("has no column header");
    const std::vector<std::string> cols = split_csv(header);
    const auto ns = std::find(cols.begin(), cols.end(), "noise_seed");
    if (cols.empty() || cols.front() != "index" || ns == cols.end())
      fail("the column header is not a vsfc verify header");
    columns = cols.size();
    dims = static_cast<int>(ns - cols.begin()) - 1;
  }

  /// The next row (false after the last one). Throws InputError naming the file and line for a
  /// line that is not a whole row of this shard.
  bool next(std::string& line, SampleResult& r) {
    if (!interrupted.empty() || !getline(line)) return false;
    if (starts_with(line, kInterruptedPrefix)) {
      interrupted = line.substr(kInterruptedPrefix.size());
      std::string more;
      if (getline(more)) fail("has lines after its '# interrupted:' line");
      return false;
    }
    const std::vector<std::string> f = split_csv(line);
    if (f.size() != columns)
      fail(fmt::format("a row with {} fields, the header has {} (a truncated or garbled row)",
                       f.size(), columns));
    try {
      r = parse_row(f, dims);
    } catch (const std::exception& e) {
      fail(fmt::format("an unreadable row: {}", e.what()));
    }
    if (r.index < 0 || r.index >= samples || r.index % shard_n != shard_k - 1 ||
        r.index <= last_index_)
      fail(
          fmt::format("row of sample {}, which is not the next sample of shard {}/{} of {} "
                      "(a duplicated, reordered or foreign row)",
                      r.index, shard_k, shard_n, samples));
    last_index_ = r.index;
    return true;
  }

  [[noreturn]] void fail(const std::string& why) const {
    throw InputError(fmt::format("{} {}:{}: {}", what, path, line_, why));
  }

  std::string path, what;
  std::string method, certified, config, cert_line, replay_line, header;
  uint64_t seed = 0;
  long samples = 0, shard_k = 1, shard_n = 1;
  size_t columns = 0;
  int dims = 0;
  std::string interrupted;  ///< the trailer of a partial file, once read

 private:
  /// false at the end of the file; a last line without its line end is a truncated file.
  bool getline(std::string& l) {
    if (!std::getline(in_, l)) return false;
    ++line_;
    if (in_.eof())
      fail("the last line has no line end (a truncated file: a killed run or an incomplete copy)");
    return true;
  }
  std::ifstream in_;
  long line_ = 0;
  long last_index_ = -1;
};

/// What two sweep CSVs disagree on, in words ("" when they are of the same sweep).
std::string difference(const SweepCsv& a, const SweepCsv& b) {
  if (a.method != b.method) return fmt::format("method {} against {}", a.method, b.method);
  if (a.seed != b.seed) return fmt::format("seed {} against {}", a.seed, b.seed);
  if (a.samples != b.samples) return fmt::format("samples {} against {}", a.samples, b.samples);
  if (a.certified != b.certified || a.cert_line != b.cert_line)
    return fmt::format("certificate (certified={} against {})", a.certified, b.certified);
  if (a.config != b.config)
    return fmt::format(
        "configuration hash {} against {} (another case, other gains or other --set overrides)",
        a.config, b.config);
  if (a.header != b.header) return "column header";
  if (a.replay_line != b.replay_line)
    return fmt::format("replay command {} against {}", a.replay_line.substr(kReplayPrefix.size()),
                       b.replay_line.substr(kReplayPrefix.size()));
  return "";
}

}  // namespace

std::string sweep_config_hash(const Case& c, const std::string& method, uint64_t seed, long samples,
                              bool certify) {
  // The fully resolved case (every default filled in, every --set applied), whatever file it
  // came from; the sweep's own flags replace the [verify] keys they override.
  Case k = c;
  k.file.clear();
  k.verify.method = method;
  k.verify.seed = static_cast<long>(seed);
  k.verify.samples = samples;
  return fnv1a_hex(fmt::format("vsfc sweep v1\ncertify={}\n{}", certify, dump_case(k)));
}

std::string SweepOptions::invalid() const {
  const char* methods[] = {"grid", "lhs", "sobol", "corners", "random"};
  if (std::find(std::begin(methods), std::end(methods), method) == std::end(methods))
    return fmt::format("--method {}: allowed grid, lhs, sobol, corners, random", method);
  if (shard_n < 1 || shard_k < 1 || shard_k > shard_n)
    return fmt::format("--shard {}/{}: K must be in 1..N", shard_k, shard_n);
  return "";
}

namespace {

/// The checks of a case and options before any sample; the sample count N of the sweep.
long checked_sample_count(const Case& c, const SweepOptions& o, const VerifyBox& box) {
  if (c.simulate.start != "contact")
    throw InputError(fmt::format("{}: vsfc verify starts in contact (simulate.start = \"contact\")",
                                 c.where("simulate.start")));
  if (c.controller.law != "sign" && c.controller.law != "sat")
    throw InputError(fmt::format(
        "{}: vsfc verify checks the sign and saturation laws (|w| <= u0); controller.law = \"{}\"",
        c.where("controller.law"), c.controller.law));
  (void)spec_duration_s(c);  // a spec that cannot be decided is bad input, before any sample
  const long N = method_size(o.method, o.samples, box.dims());
  if (const std::string why = o.invalid(); !why.empty()) throw InputError(why);
  if (o.shard_n > N)
    throw InputError(fmt::format(
        "--shard {}/{}: N = {} is more than the {} samples of this sweep (method {}); a shard "
        "would be empty",
        o.shard_k, o.shard_n, o.shard_n, N, o.method));
  return N;
}

/// A report with what is known before the first sample (no sample accumulated yet).
SweepReport empty_report(const Case& c, const SweepOptions& o, const VerifyBox& box, long N) {
  SweepReport rep;
  rep.filippov_evaluated = c.robot.interface != "joint_position";
  rep.method = o.method;
  rep.seed = o.seed;
  rep.box_names = box.names;
  rep.replay_prefix = o.replay_prefix;
  // This shard's samples are first, first + n, ...: no list of indices is kept.
  rep.planned = (N - (o.shard_k - 1) + o.shard_n - 1) / o.shard_n;
  rep.config = sweep_config_hash(c, o.method, o.seed, o.samples, o.certify);
  rep.stiffness_seen =
      c.tool.sensor == "compliant"
          ? fmt::format(
                "the series stiffness of sensor and environment, k_s K_e / (k_s + K_e) "
                "({:.6g} N/m at nominal)",
                loop_stiffness(c))
          : "the environment's K_e (rigid sensor)";
  return rep;
}

/// One shard's sampling: worker threads evaluate samples, the rows stream to -o and the partial
/// file's temporary in index order (memory holds only completed, unwritten rows), and each row
/// is accumulated into the report as it is written.
class SampleLoop {
 public:
  SampleLoop(const Case& c, const SweepOptions& o, const VerifyBox& box, long N,
             const Certificate& cert, SweepReport& rep)
      : c_(c),
        o_(o),
        box_(box),
        N_(N),
        cert_(cert),
        rep_(rep),
        first_(o.shard_k - 1),
        stride_(o.shard_n),
        count_(rep.planned),
        Ks18_(matched_surface_gain(c)) {}

  /// Checks and indexes the resume file: its samples are taken as they are, in their place in
  /// index order.
  void read_resume() {
    if (o_.resume_path.empty()) return;
    auto check = std::make_unique<SweepCsv>(o_.resume_path, "--resume");
    const SweepCsv& f = *check;
    auto refuse = [&](const std::string& what) {
      throw InputError(fmt::format(
          "--resume {}: a sweep of another configuration: {} (this run: method {}, seed {}, "
          "{} samples, shard {}/{}, config {})",
          o_.resume_path, what, o_.method, o_.seed, N_, o_.shard_k, o_.shard_n, rep_.config));
    };
    if (f.method != o_.method) refuse(fmt::format("method {}", f.method));
    if (f.seed != o_.seed) refuse(fmt::format("seed {}", f.seed));
    if (f.samples != N_) refuse(fmt::format("{} samples", f.samples));
    if (f.shard_k != o_.shard_k || f.shard_n != o_.shard_n)
      refuse(fmt::format("shard {}/{}", f.shard_k, f.shard_n));
    if (f.certified != certified_text(rep_.certificate))
      refuse(fmt::format("certified={} (--certify differs)", f.certified));
    if (f.config != rep_.config)
      refuse(
          fmt::format("config {} (another case, other gains or other --set overrides)", f.config));
    if (f.header + "\n" != csv_header(box_)) refuse("another column header");
    std::string line;
    SampleResult r;
    while (check->next(line, r)) resumed_.push_back(r.index);
    resume_ = std::make_unique<SweepCsv>(o_.resume_path, "--resume");  // read again, in order
    rep_.resumed = static_cast<long>(resumed_.size());
  }

  /// Opens the outputs, writes the preamble and the resumed rows that come first, then runs the
  /// workers until every sample is done, a stop is requested or a write fails (rethrown).
  void run(const std::string& preamble) {
    if (!o_.csv_path.empty()) out_.emplace(o_.csv_path, "-o");
    if (!o_.partial_path.empty()) {
      try {
        partial_.emplace(o_.partial_path, "partial file");
      } catch (const std::exception& e) {  // e.g. a read-only working directory: run all the same
        fmt::print(stderr, "vsfc verify: warning: {}; an interruption would keep no sample\n",
                   e.what());
      }
    }
    emit(preamble);
    done_ = rep_.resumed;
    drain();
    const int jobs = o_.jobs > 0 ? o_.jobs : std::max(1u, std::thread::hardware_concurrency());
    std::vector<std::thread> pool;
    for (int j = 0; j < jobs; ++j) pool.emplace_back([this] { worker(); });
    for (auto& t : pool) t.join();
    if (write_error_) std::rethrow_exception(write_error_);
    if (o_.progress && tty_) fmt::print(stderr, "\n");
    rep_.completed = done_;
  }

  /// After run(): the worst-case search of a complete sweep and the commit of -o; when stopped,
  /// the partial file for --resume.
  void finish() {
    const bool complete = next_write_ == count_;
    if (complete && rep_.worst) rep_.worst_command = rep_.replay(rep_.worst->values);
    if (complete && o_.search_evals > 0 && rep_.worst)
      search_worst_case(c_, rep_.worst->values, o_.search_evals, rep_, o_.stop, &cert_);
    if (complete && !rep_.search_interrupted) {
      if (out_) out_->commit();
      return;  // the partial file's temporary goes with `partial_`
    }
    // Stopped: -o keeps its previous content; the completed rows, in index order, go to the
    // partial file for --resume: the rows written so far, then the completed rows after the gap
    // (computed or resumed, merged by index).
    rep_.interrupted = true;
    if (!partial_) return;
    std::string line;
    SampleResult r;
    bool have_resumed = resume_ && resume_->next(line, r);
    for (auto it = pending_.begin(); it != pending_.end() || have_resumed;) {
      if (have_resumed && (it == pending_.end() || r.index < it->first)) {
        partial_->write(line + "\n");
        have_resumed = resume_->next(line, r);
      } else {
        partial_->write(csv_row(it->second));
        ++it;
      }
    }
    partial_->write(fmt::format("{}{} of {} samples of this shard done{}\n", kInterruptedPrefix,
                                rep_.completed, count_,
                                complete ? "; the worst-case search did not finish" : ""));
    partial_->commit();
    rep_.partial_path = o_.partial_path;
  }

 private:
  bool is_resumed(long i) const { return std::binary_search(resumed_.begin(), resumed_.end(), i); }

  void emit(const std::string& text) {
    if (out_) out_->write(text);
    if (partial_) partial_->write(text);
  }

  /// Writes every row whose turn has come: resumed rows from the file, computed ones when done.
  void drain() {
    while (next_write_ < count_) {
      const long i = first_ + next_write_ * stride_;
      if (is_resumed(i)) {
        std::string line;
        SampleResult r;
        if (!resume_->next(line, r) || r.index != i)
          throw RuntimeFailure(
              fmt::format("--resume {}: changed while being read", o_.resume_path));
        emit(line + "\n");
        accumulate(rep_, r);
      } else {
        auto it = pending_.find(i);
        if (it == pending_.end()) return;
        emit(csv_row(it->second));
        accumulate(rep_, it->second);
        pending_.erase(it);
      }
      ++next_write_;
    }
  }

  /// Sample i: its case, its evaluation; a sample that cannot even start (an unreachable pose,
  /// say) is a failed sample with its reason, since no exception may escape a worker thread.
  SampleResult sample(long i) const {
    std::vector<double> values;
    SampleResult r;
    try {
      const Case ci =
          sample_case(c_, box_, unit_point(o_.method, o_.seed, N_, i, box_.dims()), i, values);
      r = evaluate_sample(ci, i, values, Ks18_, &cert_);
    } catch (const std::exception& e) {
      r = failed_sample(i, values, e.what());
    }
    clean_texts(r);
    return r;
  }

  void worker() {
    for (;;) {
      const long k = next_++;
      if (k >= count_) return;
      const long i = first_ + k * stride_;
      if (is_resumed(i)) continue;
      if (o_.stop && o_.stop()) return;  // sample i stays undone: the partial file lacks it
      SampleResult r = sample(i);
      std::lock_guard<std::mutex> lock(mu_);
      pending_.emplace(i, std::move(r));
      try {
        drain();
      } catch (...) {  // a full disk: stop the others, rethrow after the join
        if (!write_error_) write_error_ = std::current_exception();
        next_ = count_;
        return;
      }
      progress(++done_);
    }
  }

  void progress(long d) const {
    if (!o_.progress) return;
    if (tty_)
      fmt::print(stderr, "\r  verify: {:>6}/{} samples [{:<30}]", d, count_,
                 std::string(static_cast<size_t>(30 * d / std::max(1L, count_)), '#'));
    else if (d == count_ || d % std::max(1L, count_ / 10) == 0)
      fmt::print(stderr, "  verify: {}/{} samples\n", d, count_);
  }

  const Case& c_;
  const SweepOptions& o_;
  const VerifyBox& box_;
  const long N_;
  const Certificate& cert_;
  SweepReport& rep_;
  const long first_, stride_, count_;
  const double Ks18_;
  const bool tty_ = ::isatty(2);
  std::vector<long> resumed_;  // sorted
  std::unique_ptr<SweepCsv> resume_;
  std::optional<OutputFile> out_, partial_;
  std::mutex mu_;
  std::map<long, SampleResult> pending_;  // by sample index
  long next_write_ = 0;                   // position in this shard's samples
  std::atomic<long> next_{0};
  std::atomic<long> done_{0};
  std::exception_ptr write_error_;
};

}  // namespace

SweepReport run_sweep(const Case& c, const SweepOptions& o) {
  check_runnable(c);
  const VerifyBox box = verify_box(c);
  const long N = checked_sample_count(c, o, box);
  SweepReport rep = empty_report(c, o, box, N);
  // The certificate is computed once; every sample is checked against it when it applies.
  const Certificate cert = certify(c, o.jobs);
  if (o.certify) rep.certificate = cert;
  SampleLoop loop(c, o, box, N, cert, rep);
  const std::string preamble = csv_preamble(rep, N, box, o.shard_k, o.shard_n);
  loop.read_resume();
  loop.run(preamble);
  loop.finish();
  return rep;
}

SweepReport merge_shards(const std::vector<std::string>& csvs, const std::string& out_csv) {
  if (csvs.empty()) throw InputError("merge: no shard CSVs given");
  std::vector<std::unique_ptr<SweepCsv>> files;
  for (const auto& p : csvs) files.push_back(std::make_unique<SweepCsv>(p, "shard"));
  const SweepCsv& a = *files.front();
  const long n = a.shard_n;
  std::vector<SweepCsv*> by_k(static_cast<size_t>(n) + 1, nullptr);
  for (const auto& f : files) {
    if (const std::string d = difference(a, *f); !d.empty())
      throw InputError(
          fmt::format("shard {}: not a shard of the same sweep as {}: {}", f->path, a.path, d));
    if (f->shard_n != n)
      throw InputError(
          fmt::format("shard {}: is shard {}/{}, but {} is shard {}/{} (mixed shard "
                      "counts)",
                      f->path, f->shard_k, f->shard_n, a.path, a.shard_k, a.shard_n));
    SweepCsv*& slot = by_k[static_cast<size_t>(f->shard_k)];
    if (slot)
      throw InputError(fmt::format("shard {}: is shard {}/{}, and so is {}", f->path, f->shard_k, n,
                                   slot->path));
    slot = f.get();
  }
  std::vector<std::string> missing;
  for (long k = 1; k <= n; ++k)
    if (!by_k[static_cast<size_t>(k)]) missing.push_back(fmt::format("{}/{}", k, n));
  if (!missing.empty())
    throw InputError(fmt::format(
        "merge: the shard set is incomplete: missing shard {} of the sweep of {} samples (every "
        "K of 1..{} must be given exactly once)",
        fmt::join(missing, ", "), a.samples, n));
  SweepReport rep;
  rep.method = a.method;
  rep.seed = a.seed;
  rep.config = a.config;
  rep.certificate = certificate_from(nlohmann::json::parse(a.cert_line.substr(kCertPrefix.size())));
  const std::vector<std::string> cols = split_csv(a.header);
  rep.box_names.assign(cols.begin() + 1, cols.begin() + 1 + a.dims);
  rep.replay_prefix =
      nlohmann::json::parse(a.replay_line.substr(kReplayPrefix.size())).get<std::string>();
  std::optional<OutputFile> out;
  if (!out_csv.empty()) out.emplace(out_csv, "-o");
  if (out)
    out->write(fmt::format("{}{}\n{}\n{}\n", meta_line(rep, a.samples), a.cert_line, a.replay_line,
                           a.header));
  // Sample i is row i / n of shard i % n + 1: the shards are read side by side, in index order.
  std::string line;
  SampleResult r;
  for (long i = 0; i < a.samples; ++i) {
    SweepCsv& f = *by_k[static_cast<size_t>(i % n + 1)];
    if (!f.next(line, r))
      f.fail(fmt::format(
          "sample {} of shard {}/{} is missing{}", i, f.shard_k, n,
          f.interrupted.empty()
              ? ""
              : fmt::format(": an interrupted run's partial file ({}); finish it with the "
                            "command it printed (--resume)",
                            f.interrupted)));
    if (r.index != i)
      f.fail(
          fmt::format("row of sample {} where sample {} was expected (missing rows)", r.index, i));
    if (out) out->write(line + "\n");
    accumulate(rep, r);
  }
  for (const auto& f : files) {
    if (f->next(line, r)) f->fail(fmt::format("an extra row (sample {})", r.index));
    if (!f->interrupted.empty())
      f->fail(fmt::format("an interrupted run's partial file ({}); finish it with --resume",
                          f->interrupted));
  }
  if (rep.worst) rep.worst_command = rep.replay(rep.worst->values);
  if (out) out->commit();
  return rep;
}

namespace {

nlohmann::json stats_json(const SweepReport& r, const ItemStats& s) {
  return {{"failed", s.failed},
          {"worst", finite_or_null(s.worst)},
          {"worst_index", s.worst_index},
          {"worst_parameters", s.worst_values},
          {"replay", s.worst_index == -1 ? "" : r.replay(s.worst_values)}};
}

}  // namespace

std::string report_json(const SweepReport& r) {
  nlohmann::json j;
  j["samples"] = r.samples;
  j["passed"] = r.passed;
  j["failed"] = r.failed;
  j["method"] = r.method;
  j["seed"] = r.seed;
  if (r.worst) {
    nlohmann::json w;
    w["index"] = r.worst->index;
    w["parameters"] = r.worst->values;
    nlohmann::json m;
    for (int i = 0; i < 4; ++i)
      m[kConditionNames[i]] = r.worst->conditions[static_cast<size_t>(i)].min_margin;
    w["margins"] = m;
    w["normalised_margin"] = normalised_margin(*r.worst);
    w["replay"] = r.worst_command;
    if (r.search_best) {
      nlohmann::json sb;
      sb["parameters"] = r.search_best->values;
      sb["normalised_margin"] = normalised_margin(*r.search_best);
      sb["fails"] = r.search_failed;
      nlohmann::json sm;
      for (int i = 0; i < 4; ++i)
        sm[kConditionNames[i]] = r.search_best->conditions[static_cast<size_t>(i)].min_margin;
      sb["margins"] = sm;
      sb["evaluations"] = r.search_evaluations;
      sb["nlopt"] = r.search_result;
      sb["replay"] = r.replay(r.search_best->values);
      w["search"] = sb;
    }
    j["worst"] = w;
  } else {
    j["worst"] = nullptr;
  }
  j["certified"] = r.certificate ? nlohmann::json(r.certificate->certified) : nlohmann::json();
  nlohmann::json cond;
  for (int i = 0; i < 4; ++i) {
    const auto& k = r.conditions[static_cast<size_t>(i)];
    cond[kConditionNames[i]] = {
        {"holds_everywhere_sampled", k.holds},
        {"min_margin", finite_or_null(k.min_margin)},
        {"unit", kConditionUnits[i]},
        {"kind", "sampled"},
        {"decides", i == 3},
        {"stats", stats_json(r, r.condition_stats[static_cast<size_t>(i)])}};
  }
  cond["paper_22_under_18"]["min_margin_paper_convention_m_s2"] =
      finite_or_null(r.paper_margin_paper_units);
  cond["paper_22_under_18"]["Ks_implied_by_18"] = r.Ks18;

  j["conditions"] = cond;
  nlohmann::json spec;
  for (int i = 0; i < kSpecItems; ++i) {
    nlohmann::json e = stats_json(r, r.spec_stats[static_cast<size_t>(i)]);
    e["unit"] = kSpecUnits[i];
    e["limit"] = finite_or_null(r.spec_limits[static_cast<size_t>(i)]);
    spec[kSpecNames[i]] = e;
  }
  j["spec"] = spec;
  j["certificate"] = certificate_json(r.certificate);
  j["contradictions"] = {{"samples", r.contradicted}, {"first", r.first_contradiction}};
  return j.dump(2) + "\n";
}

}  // namespace vsfc

// ---------------------------------------------------------------------------------------------
// Worst-case search

namespace vsfc {

namespace {

struct SearchState {
  const Case* base = nullptr;
  const Certificate* cert = nullptr;
  const VerifyBox* box = nullptr;
  long evals = 0;
  std::optional<SampleResult> best;
  double best_value = kInf;
  const std::function<bool()>* stop = nullptr;
  nlopt_opt opt = nullptr;
  bool stopped = false;
};

double search_objective(unsigned n, const double* u, double* grad, void* data) {
  (void)grad;
  auto& s = *static_cast<SearchState*>(data);
  if (s.stop && *s.stop && (*s.stop)()) {
    s.stopped = true;
    nlopt_force_stop(s.opt);
    return 1e6;
  }
  std::vector<double> uu(u, u + n), values;
  const long index = -1 - s.evals;  // search points are numbered -1, -2, ...
  SampleResult r;
  try {
    const Case ci = sample_case(*s.base, *s.box, uu, 0, values);
    r = evaluate_sample(ci, index, values, matched_surface_gain(*s.base), s.cert);
  } catch (const std::exception& e) {
    // A point that cannot even start (an unreachable pose at this stiffness, say) is a failing
    // point; no exception may cross NLopt's C frames.
    r = failed_sample(index, values, e.what());
  }
  ++s.evals;
  double m = normalised_margin(r);
  if (!std::isfinite(m)) m = m > 0 ? 1e6 : -1e6;  // NLopt never sees NaN or infinity
  if (m < s.best_value) s.best_value = m, s.best = r;
  return m;
}

}  // namespace

std::string nlopt_result_words(int code) {
  switch (static_cast<nlopt_result>(code)) {
    case NLOPT_SUCCESS:
      return "success";
    case NLOPT_STOPVAL_REACHED:
      return "stop value reached";
    case NLOPT_FTOL_REACHED:
      return "function tolerance reached";
    case NLOPT_XTOL_REACHED:
      return "parameter tolerance reached";
    case NLOPT_MAXEVAL_REACHED:
      return "evaluation budget used";
    case NLOPT_MAXTIME_REACHED:
      return "time limit reached";
    case NLOPT_ROUNDOFF_LIMITED:
      return "round-off limited";
    case NLOPT_FORCED_STOP:
      return "forced stop";
    case NLOPT_OUT_OF_MEMORY:
      return "out of memory";
    case NLOPT_INVALID_ARGS:
      return "invalid arguments";
    default:
      return "failure";
  }
}

void search_worst_case(const Case& c, const std::vector<double>& start_values, int evals,
                       SweepReport& rep, const std::function<bool()>& stop,
                       const Certificate* given, int jobs) {
  const VerifyBox box = verify_box(c);
  const unsigned d = static_cast<unsigned>(box.dims());
  SearchState s;
  s.base = &c;
  s.box = &box;
  const Certificate cert = given ? Certificate{} : certify(c, jobs);
  s.cert = given ? given : &cert;
  s.stop = &stop;
  std::vector<double> lo(d, 0.0), hi(d, 1.0), u(d);
  for (unsigned j = 0; j < d; ++j) {
    const double w = box.hi[j] - box.lo[j];
    u[j] = w > 0 ? std::clamp((start_values[j] - box.lo[j]) / w, 0.0, 1.0) : 0.5;
  }
  // A global stage, then a local polish from the best point found (started at the worst sample).
  const int global = std::max(1, evals * 2 / 3), local = std::max(1, evals - global);
  std::string words;
  for (int stage = 0; stage < 2; ++stage) {
    if (s.stopped) break;
    nlopt_opt opt = nlopt_create(stage == 0 ? NLOPT_GN_DIRECT_L : NLOPT_LN_SBPLX, d);
    s.opt = opt;
    nlopt_set_lower_bounds(opt, lo.data());
    nlopt_set_upper_bounds(opt, hi.data());
    nlopt_set_min_objective(opt, search_objective, &s);
    nlopt_set_maxeval(opt, stage == 0 ? global : local);
    nlopt_set_xtol_rel(opt, 1e-4);
    if (stage == 1 && s.best) {
      for (unsigned j = 0; j < d; ++j) {
        const double w = box.hi[j] - box.lo[j];
        u[j] = w > 0 ? (s.best->values[j] - box.lo[j]) / w : 0.5;
      }
      const double step = 0.05;
      std::vector<double> dx(d, step);
      nlopt_set_initial_step(opt, dx.data());
    }
    double f = 0;
    const nlopt_result res = nlopt_optimize(opt, u.data(), &f);
    words += fmt::format("{}{}: {}", stage ? "; " : "", stage == 0 ? "DIRECT-L" : "Sbplx",
                         nlopt_result_words(res));
    nlopt_destroy(opt);
  }
  rep.search_interrupted = s.stopped;
  rep.search_best = s.best;
  rep.search_result = words;
  rep.search_evaluations = s.evals;
  // A failing point found by the search fails the sweep like a failing sample.
  rep.search_failed = s.best && (!s.best->pass || normalised_margin(*s.best) < 0);
}

}  // namespace vsfc

#include <rbc/comparison/compare.hpp>
#include <rbc/io/csv.hpp>
#include <rbc/run/contract.hpp>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <limits>
#include <stdexcept>

namespace rbc::comparison {

namespace {

namespace c = run::contract;

struct Series {
  std::vector<double> t, di, cx, u;
  nlohmann::json summary;
};

Series load(const std::filesystem::path& dir) {
  Series s;
  const io::CsvTable tab = io::read_csv(dir / c::timeseries);
  try {
    s.t = tab.column(std::string(c::col::t));
    s.di = tab.column(std::string(c::col::di));
    s.cx = tab.column(std::string(c::col::centroid_x));
    s.u = tab.column(std::string(c::col::u_cell));
  } catch (const std::out_of_range& e) {
    throw std::runtime_error((dir / c::timeseries).string() + ": " + e.what() + " (a run with a cell is needed)");
  }
  if (s.t.size() < 2) throw std::runtime_error((dir / c::timeseries).string() + ": fewer than two samples");
  std::ifstream f(dir / c::summary);
  if (!f) throw std::runtime_error((dir / c::summary).string() + ": missing (the run did not finish)");
  s.summary = nlohmann::json::parse(f);
  return s;
}

// Linear interpolation of y(x) at xq; x increasing.
double interp(const std::vector<double>& x, const std::vector<double>& y, double xq) {
  if (xq <= x.front()) return y.front();
  if (xq >= x.back()) return y.back();
  const auto it = std::upper_bound(x.begin(), x.end(), xq);
  const auto i = static_cast<std::size_t>(it - x.begin());
  const double w = (xq - x[i - 1]) / (x[i] - x[i - 1]);
  return (1 - w) * y[i - 1] + w * y[i];
}

// Time at which the centroid first reaches x (linear between samples); NaN if never.
double time_at(const Series& s, double x) {
  for (std::size_t i = 1; i < s.t.size(); ++i) {
    if (s.cx[i - 1] < x && s.cx[i] >= x) {
      return s.t[i - 1] + (x - s.cx[i - 1]) / (s.cx[i] - s.cx[i - 1]) * (s.t[i] - s.t[i - 1]);
    }
  }
  return std::numeric_limits<double>::quiet_NaN();
}

nlohmann::json method_block(const Series& s, const cases::ChannelGeometry& g) {
  const auto peak = static_cast<std::size_t>(std::max_element(s.di.begin(), s.di.end()) - s.di.begin());
  const double t_in = time_at(s, g.stenosis_start()), t_out = time_at(s, g.stenosis_end());
  nlohmann::json j{{"peak_di", s.di[peak]},
                   {"peak_di_time_s", s.t[peak]},
                   {"peak_di_centroid_x_m", s.cx[peak]},
                   {"wall_time_s", s.summary.value(std::string(c::key::wall_time), 0.0)},
                   {"status", s.summary.value(std::string(c::key::status), std::string("?"))}};
  // null when the cell did not get through the stenosis within the run
  if (std::isfinite(t_in) && std::isfinite(t_out))
    j["transit_time_s"] = t_out - t_in;
  else
    j["transit_time_s"] = nullptr;
  return j;
}

// Cell k's rows of a run's cells.csv as a series (the run's summary beside it).
Series load_cell(const std::filesystem::path& dir, const io::CsvTable& tab, int k) {
  Series s;
  const auto t = tab.column(std::string(c::col::t)), cell = tab.column(std::string(c::col::cell));
  const auto di = tab.column(std::string(c::col::di)), cx = tab.column(std::string(c::col::centroid_x));
  const auto u = tab.column(std::string(c::col::u_cell));
  for (std::size_t r = 0; r < t.size(); ++r) {
    if (static_cast<int>(cell[r]) != k) continue;
    s.t.push_back(t[r]);
    s.di.push_back(di[r]);
    s.cx.push_back(cx[r]);
    s.u.push_back(u[r]);
  }
  if (s.t.size() < 2) throw std::runtime_error((dir / c::cells).string() + ": fewer than two samples of a cell");
  std::ifstream f(dir / c::summary);
  s.summary = nlohmann::json::parse(f);
  return s;
}

// The differences of one cell's DI(t) and DI(x) between the two runs
// (rows into `csv` when given).
nlohmann::json compare_series(const Series& a, const Series& b, const cases::ChannelGeometry& g, io::CsvWriter* csv) {
  const double t_end = std::min(a.t.back(), b.t.back());
  double max_dt = 0.0, sum2 = 0.0;
  std::size_t n = 0;
  // DI(t)'s difference split at each of a's samples whose centroid lies within
  // b's range: timing = DI_b(x_a(t)) − DI_b(t), what b's own shape gives where
  // a's cell is; shape = DI_a(t) − DI_b(x_a(t)), a's shape at that place. They
  // add up to the DI(t) difference, and may cancel in it (correlation near −1:
  // docs/BENCHMARKS.md 9, session 39). b's centroid must move forward.
  const bool b_forward = std::is_sorted(b.cx.begin(), b.cx.end());
  double sum2_timing = 0.0, sum2_shape = 0.0, cross = 0.0;
  std::size_t ns = 0;
  for (std::size_t i = 0; i < a.t.size() && a.t[i] <= t_end * (1 + 1e-12); ++i) {
    const double di_b = interp(b.t, b.di, a.t[i]);
    if (csv != nullptr)
      csv->row({a.t[i], a.di[i], di_b, a.cx[i], interp(b.t, b.cx, a.t[i]), a.u[i], interp(b.t, b.u, a.t[i])});
    const double d = std::abs(a.di[i] - di_b);
    max_dt = std::max(max_dt, d);
    sum2 += d * d;
    ++n;
    if (b_forward && a.cx[i] >= b.cx.front() && a.cx[i] <= b.cx.back()) {
      const double at_x = interp(b.cx, b.di, a.cx[i]);
      const double timing = at_x - di_b, shape = a.di[i] - at_x;
      sum2_timing += timing * timing;
      sum2_shape += shape * shape;
      cross += timing * shape;
      ++ns;
    }
  }
  // The same over centroid position (both move forward monotonically here).
  double max_dx = 0.0, sum2x = 0.0;
  std::size_t nx = 0;
  const double x_lo = std::max(a.cx.front(), b.cx.front()), x_hi = std::min(a.cx.back(), b.cx.back());
  const bool monotone = std::is_sorted(a.cx.begin(), a.cx.end()) && b_forward;
  if (monotone && x_hi > x_lo) {
    for (int k = 0; k <= 400; ++k) {
      const double x = x_lo + (x_hi - x_lo) * k / 400.0;
      const double d = std::abs(interp(a.cx, a.di, x) - interp(b.cx, b.di, x));
      max_dx = std::max(max_dx, d);
      sum2x += d * d;
      ++nx;
    }
  }
  nlohmann::json j{
      {"compared_until_s", t_end},       {"samples", n},
      {"di_max_abs_difference", max_dt}, {"di_rms_difference", n > 0 ? std::sqrt(sum2 / static_cast<double>(n)) : 0.0},
      {"sph", method_block(a, g)},       {"ib", method_block(b, g)}};
  if (nx > 0) {
    j["di_of_x_max_abs_difference"] = max_dx;
    j["di_of_x_rms_difference"] = std::sqrt(sum2x / static_cast<double>(nx));
  }
  if (ns > 0) {
    const double rt = std::sqrt(sum2_timing / static_cast<double>(ns)),
                 rs = std::sqrt(sum2_shape / static_cast<double>(ns));
    j["di_timing_rms_difference"] = rt;
    j["di_shape_rms_difference"] = rs;
    j["di_timing_shape_correlation"] = rt > 1e-12 && rs > 1e-12 ? cross / (static_cast<double>(ns) * rt * rs) : 0.0;
  }
  // Where the cells are when the comparison ends: a's centroid less b's.
  j["centroid_x_difference_at_end_m"] = interp(a.t, a.cx, t_end) - interp(b.t, b.cx, t_end);
  j["peak_di_relative_difference"] =
      std::abs(j["sph"]["peak_di"].get<double>() - j["ib"]["peak_di"].get<double>()) / j["ib"]["peak_di"].get<double>();
  return j;
}

}  // namespace

nlohmann::json compare_runs(const std::filesystem::path& sph_dir, const std::filesystem::path& ib_dir,
                            const cases::ChannelGeometry& g, const std::filesystem::path& out) {
  const Series a = load(sph_dir), b = load(ib_dir);
  std::filesystem::create_directories(out);
  io::CsvWriter csv(out / "comparison.csv", {"t_s", "di_sph", "di_ib", "centroid_x_sph_m", "centroid_x_ib_m",
                                             "u_cell_sph_mps", "u_cell_ib_mps"});
  nlohmann::json j = compare_series(a, b, g, &csv);
  j["sph_run"] = sph_dir.string();
  j["ib_run"] = ib_dir.string();
  // Several cells: every cell compared the same way, and the ensemble numbers side by side.
  if (std::filesystem::exists(sph_dir / c::cells) && std::filesystem::exists(ib_dir / c::cells)) {
    const io::CsvTable ta = io::read_csv(sph_dir / c::cells), tb = io::read_csv(ib_dir / c::cells);
    const auto ca = ta.column(std::string(c::col::cell)), cb = tb.column(std::string(c::col::cell));
    const int count = static_cast<int>(*std::max_element(ca.begin(), ca.end())) + 1;
    if (count != static_cast<int>(*std::max_element(cb.begin(), cb.end())) + 1)
      throw std::runtime_error("the two runs hold different numbers of cells");
    nlohmann::json per = nlohmann::json::array();
    double worst_peak = 0.0, worst_rms_x = 0.0;
    for (int k = 0; k < count; ++k) {
      nlohmann::json one = compare_series(load_cell(sph_dir, ta, k), load_cell(ib_dir, tb, k), g, nullptr);
      worst_peak = std::max(worst_peak, one["peak_di_relative_difference"].get<double>());
      if (one.contains("di_of_x_rms_difference"))
        worst_rms_x = std::max(worst_rms_x, one["di_of_x_rms_difference"].get<double>());
      per.push_back(std::move(one));
    }
    j["cells"] = {{"count", count},
                  {"per_cell", per},
                  {"peak_di_relative_difference_max", worst_peak},
                  {"di_of_x_rms_difference_max", worst_rms_x},
                  {"sph", a.summary.value("cells", nlohmann::json::object())},
                  {"ib", b.summary.value("cells", nlohmann::json::object())}};
  }
  return j;
}

}  // namespace rbc::comparison

#include <rbc/run/progress.hpp>

#include <unistd.h>
#include <cstdio>

namespace rbc::run {

std::string format_duration(double s) {
  char buf[32];
  if (!(s < 1e15)) return "forever";
  if (s >= 365.25 * 86400)
    std::snprintf(buf, sizeof buf, "%.3g years", s / (365.25 * 86400));
  else if (s >= 4 * 86400)
    std::snprintf(buf, sizeof buf, "%.3g days", s / 86400);
  else if (s >= 3600)
    std::snprintf(buf, sizeof buf, "%dh%02dm", static_cast<int>(s / 3600), static_cast<int>(s / 60) % 60);
  else if (s >= 60)
    std::snprintf(buf, sizeof buf, "%dm%02ds", static_cast<int>(s / 60), static_cast<int>(s) % 60);
  else
    std::snprintf(buf, sizeof buf, "%.0fs", s);
  return buf;
}

Progress::Progress(std::string tag, double t_start, double t_end, bool enabled)
    : tag_(std::move(tag)),
      t0_(t_start),
      t_end_(t_end),
      enabled_(enabled),
      tty_(isatty(fileno(stderr)) != 0),
      last_decile_(static_cast<int>(t_start / t_end * 10)),
      start_(std::chrono::steady_clock::now()),
      last_print_(start_) {}

void Progress::update(double t, const std::string& detail) {
  if (!enabled_) return;
  const auto now = std::chrono::steady_clock::now();
  const int decile = static_cast<int>(t / t_end_ * 10);
  if (!((tty_ && now - last_print_ > std::chrono::milliseconds(500)) || (!tty_ && decile > last_decile_))) return;
  const double elapsed = std::chrono::duration<double>(now - start_).count();
  const double eta = t > t0_ ? elapsed / (t - t0_) * (t_end_ - t) : 0.0;
  std::fprintf(stderr, "%s[%s] t = %.4f / %.4f ms (%5.1f %%)  %s  ETA %s%s", tty_ ? "\r" : "", tag_.c_str(), t * 1e3,
               t_end_ * 1e3, 100 * t / t_end_, detail.c_str(), format_duration(eta).c_str(), tty_ ? "   " : "\n");
  last_print_ = now;
  last_decile_ = decile;
}

void Progress::finish() {
  if (enabled_ && tty_) std::fputc('\n', stderr);
}

}  // namespace rbc::run

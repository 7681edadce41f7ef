#include <rbc/cases/phase.hpp>

#include <cstdio>
#include <exception>

namespace rbc::cases {

namespace {
const Phase* g_current = nullptr;
std::string g_current_name;  // the innermost phase's name, kept apart from the object
std::string g_unwound;       // the innermost phase an exception left (the catch comes after its destructor)
bool g_reporting = true;

double seconds_since(std::chrono::steady_clock::time_point t) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t).count();
}
}  // namespace

Phase::Phase(std::string what)
    : what_(std::move(what)),
      outer_(g_current),
      start_(std::chrono::steady_clock::now()),
      last_(start_),
      exceptions_(std::uncaught_exceptions()) {
  if (outer_ == nullptr) g_unwound.clear();
  g_current = this;
  g_current_name = what_;
}

Phase::~Phase() {
  if (std::uncaught_exceptions() > exceptions_ && g_unwound.empty()) g_unwound = what_;
  if (printed_) std::fprintf(stderr, "  %s: done in %.1f s\n", what_.c_str(), seconds_since(start_));
  g_current = outer_;
  g_current_name = outer_ != nullptr ? outer_->what_ : std::string();
}

bool Phase::due() {
  if (!g_reporting) return false;
  const auto now = std::chrono::steady_clock::now();
  if (std::chrono::duration<double>(now - start_).count() < 2.0) return false;
  if (printed_ && std::chrono::duration<double>(now - last_).count() < 5.0) return false;
  last_ = now;
  printed_ = true;
  return true;
}

void Phase::tick(const std::string& detail) {
  if (!due()) return;
  std::fprintf(stderr, "  %s: %s (%.0f s so far)\n", what_.c_str(), detail.c_str(), seconds_since(start_));
}

void Phase::tick(const std::string& detail, double fraction) {
  if (!due()) return;
  const double t = seconds_since(start_);
  if (fraction > 0.0 && fraction < 1.0) {
    std::fprintf(stderr, "  %s: %s, %.0f %% (%.0f s so far, ~%.0f s to go)\n", what_.c_str(), detail.c_str(),
                 100.0 * fraction, t, t * (1.0 - fraction) / fraction);
  } else {
    std::fprintf(stderr, "  %s: %s (%.0f s so far)\n", what_.c_str(), detail.c_str(), t);
  }
}

void Phase::set_reporting(bool on) { g_reporting = on; }

std::string current_phase() {
  if (!g_unwound.empty()) return g_unwound;
  return g_current != nullptr ? g_current_name : "setting up the run";
}

}  // namespace rbc::cases

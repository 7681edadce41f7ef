#include <rbc/run/checkpoint.hpp>
#include <rbc/version.hpp>

#include <cmath>
#include <stdexcept>

namespace rbc::run {

void stamp(io::Record& r, const std::string& format, double version, const std::string& case_text) {
  r.texts["format"] = format;
  r.texts["rbcflow_version"] = std::string(rbc::version());
  r.texts["rbcflow_commit"] = std::string(rbc::git_commit());
  r.texts["case_fingerprint"] = io::fingerprint(case_text);
  r.scalars["format_version"] = version;
}

void check_stamp(const io::Record& r, const std::string& format, double version, const std::string& case_text,
                 const std::filesystem::path& file) {
  auto refuse = [&](const std::string& why) { return std::runtime_error(file.string() + ": " + why); };
  const auto it = r.texts.find("format");
  if (it == r.texts.end()) throw refuse("not an rbcflow checkpoint");
  if (it->second != format) throw refuse("a " + it->second + ", not a " + format);
  if (r.scalar("format_version") != version) {
    throw refuse("checkpoint format version " + std::to_string(r.scalar("format_version")) + ", this rbcflow reads " +
                 std::to_string(version));
  }
  if (r.text("case_fingerprint") != io::fingerprint(case_text)) {
    throw refuse("the checkpoint was written for another case (its case.used.toml differs); it cannot be resumed here");
  }
}

std::string checkpoint_format(const std::filesystem::path& file) { return io::read_record_text(file, "format"); }

void put(io::Record& r, const OutputCursor& c) {
  r.scalars["next_sample"] = c.next_sample;
  r.scalars["next_field"] = c.next_field;
  r.scalars["next_shape"] = static_cast<double>(c.next_shape);
  r.scalars["profile_done"] = c.profile_done ? 1.0 : 0.0;
  r.scalars["throat_done"] = c.throat_done ? 1.0 : 0.0;
}

OutputCursor get_cursor(const io::Record& r) {
  OutputCursor c;
  c.next_sample = r.scalar("next_sample");
  c.next_field = r.scalar("next_field");
  const double shape = r.scalar("next_shape");
  if (!(std::isfinite(c.next_sample) && std::isfinite(c.next_field) && shape >= 0.0 && shape <= 1e9 &&
        shape == std::floor(shape))) {
    throw std::runtime_error("the output cursor is out of range (corrupt?)");
  }
  c.next_shape = static_cast<std::size_t>(shape);
  c.profile_done = r.scalar("profile_done") != 0.0;
  c.throat_done = r.scalar("throat_done") != 0.0;
  return c;
}

}  // namespace rbc::run

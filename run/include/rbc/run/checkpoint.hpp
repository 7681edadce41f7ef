#pragma once
/// \file
/// \brief What both methods' checkpoints share: the stamp that ties a
/// checkpoint to its format, version and case, and the run driver's position
/// in its outputs. The solver state itself is each method's own.

#include <rbc/io/record.hpp>

#include <cstddef>
#include <filesystem>
#include <string>

namespace rbc::run {

/// \brief Where the run driver is in its outputs: the next sample, field
/// snapshot and shape times, and whether the profile and the throat shape are
/// written.
struct OutputCursor {
  double next_sample = 0.0, next_field = 0.0;
  std::size_t next_shape = 0;
  bool profile_done = false, throat_done = false;
};

/// \brief Marks a record as a checkpoint of `format` (e.g.
/// "rbcflow-sph-checkpoint") at `version`, written by this rbcflow for the
/// case whose case.used.toml is `case_text`.
void stamp(io::Record& r, const std::string& format, double version, const std::string& case_text);

/// \brief Throws std::runtime_error naming `file` and the reason when the
/// record is not a `format` checkpoint, has another version, or was written
/// for another case.
void check_stamp(const io::Record& r, const std::string& format, double version, const std::string& case_text,
                 const std::filesystem::path& file);

/// \brief The checkpoint format named in a checkpoint file (e.g.
/// "rbcflow-ib-checkpoint"); throws std::runtime_error naming the file when it
/// cannot be read or is no checkpoint.
[[nodiscard]] std::string checkpoint_format(const std::filesystem::path& file);

void put(io::Record& r, const OutputCursor& c);
[[nodiscard]] OutputCursor get_cursor(const io::Record& r);

}  // namespace rbc::run

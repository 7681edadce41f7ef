#pragma once
/// \file
/// \brief A flat record of named arrays and scalars in one HDF5 file: the
/// storage behind checkpoints. Written atomically (temporary file, rename).

#include <filesystem>
#include <map>
#include <stdexcept>
#include <string>
#include <vector>

namespace rbc::io {

struct Record {
  std::map<std::string, std::vector<double>> reals;
  std::map<std::string, std::vector<long long>> integers;
  std::map<std::string, double> scalars;
  std::map<std::string, std::string> texts;

  /// Accessors that throw std::runtime_error naming the missing entry.
  [[nodiscard]] const std::vector<double>& real(const std::string& name) const;
  [[nodiscard]] const std::vector<long long>& integer(const std::string& name) const;
  [[nodiscard]] double scalar(const std::string& name) const;
  [[nodiscard]] const std::string& text(const std::string& name) const;
};

/// \brief Writes the record to `path` (via `path`.tmp and a rename).
void write_record_atomic(const std::filesystem::path& path, const Record& r);
/// \brief Reads a record; throws std::runtime_error naming the file if it is
/// missing, not HDF5, or not a record.
[[nodiscard]] Record read_record(const std::filesystem::path& path);

/// \brief One text entry of a record, read without the rest of the file;
/// throws std::runtime_error naming the file and the entry.
[[nodiscard]] std::string read_record_text(const std::filesystem::path& path, const std::string& name);

/// \brief FNV-1a 64-bit hash of a text, as 16 hex digits (stable across builds).
[[nodiscard]] std::string fingerprint(const std::string& text);

}  // namespace rbc::io

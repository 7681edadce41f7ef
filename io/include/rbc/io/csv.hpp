#pragma once
/// \file
/// \brief A CSV time series with a header row, flushed row by row so a killed
/// run leaves every completed row on disk.

#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

namespace rbc::io {

/// \brief Appends rows of numbers under a fixed header.
class CsvWriter {
 public:
  /// Creates (truncates) `path` and writes the header; with `append`, opens an
  /// existing file (written with the same columns) and adds rows at its end.
  CsvWriter(const std::filesystem::path& path, std::vector<std::string> columns, bool append = false);
  ~CsvWriter();
  CsvWriter(const CsvWriter&) = delete;
  CsvWriter& operator=(const CsvWriter&) = delete;

  /// \brief One row; its size must equal the number of columns. Throws std::runtime_error
  /// naming the file and why (a full disk, the file-size limit) when it cannot be written.
  void row(const std::vector<double>& values);
  [[nodiscard]] const std::vector<std::string>& columns() const { return columns_; }

 private:
  void flush();  // throws, naming the file and why, when the rows did not reach it

  std::FILE* file_ = nullptr;
  std::vector<std::string> columns_;
  std::filesystem::path path_;
};

/// \brief A CSV file read back: header and numeric rows (for tests and the comparison).
struct CsvTable {
  std::vector<std::string> columns;
  std::vector<std::vector<double>> rows;
  /// Column by name; throws std::out_of_range naming the column if absent.
  [[nodiscard]] std::vector<double> column(const std::string& name) const;
};

/// \brief Reads a numeric CSV written by CsvWriter. Throws std::runtime_error naming the file.
[[nodiscard]] CsvTable read_csv(const std::filesystem::path& path);

/// \brief Keeps only the rows whose first column is ≤ t_max (atomically): a
/// resumed run drops what was written after its checkpoint.
void truncate_csv_after(const std::filesystem::path& path, double t_max);

}  // namespace rbc::io

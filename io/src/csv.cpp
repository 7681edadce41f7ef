#include <rbc/io/atomic_file.hpp>
#include <rbc/io/csv.hpp>

#include <algorithm>
#include <cerrno>
#include <fstream>
#include <sstream>
#include <stdexcept>

namespace rbc::io {

CsvWriter::CsvWriter(const std::filesystem::path& path, std::vector<std::string> columns, bool append)
    : columns_(std::move(columns)), path_(path) {
  errno = 0;
  file_ = std::fopen(path.c_str(), append ? "a" : "w");
  if (file_ == nullptr) throw std::runtime_error("cannot write " + path.string() + ": " + write_failure_reason(path));
  if (append) return;
  for (std::size_t i = 0; i < columns_.size(); ++i) std::fprintf(file_, "%s%s", i ? "," : "", columns_[i].c_str());
  std::fputc('\n', file_);
  flush();
}

void CsvWriter::flush() {
  if (std::fflush(file_) != 0 || std::ferror(file_) != 0)
    throw std::runtime_error("cannot write " + path_.string() + ": " + write_failure_reason(path_));
}

CsvWriter::~CsvWriter() {
  if (file_ != nullptr) std::fclose(file_);
}

void CsvWriter::row(const std::vector<double>& values) {
  if (values.size() != columns_.size()) {
    throw std::logic_error("CSV row of " + std::to_string(values.size()) + " values for " +
                           std::to_string(columns_.size()) + " columns in " + path_.string());
  }
  errno = 0;
  for (std::size_t i = 0; i < values.size(); ++i) std::fprintf(file_, "%s%.10g", i ? "," : "", values[i]);
  std::fputc('\n', file_);
  flush();  // a killed run keeps every finished row; a full disk is an error, not a lost row
}

void truncate_csv_after(const std::filesystem::path& path, double t_max) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error("cannot read " + path.string());
  std::string line, out;
  std::getline(in, line);
  out = line + "\n";
  const auto fields = std::count(line.begin(), line.end(), ',');
  while (std::getline(in, line)) {
    // A row cut short (the disk filled, or the process was killed, mid-row) is dropped.
    if (line.empty() || std::count(line.begin(), line.end(), ',') != fields) continue;
    double t = 0.0;
    try {
      t = std::stod(line.substr(0, line.find(',')));
    } catch (const std::exception&) {
      continue;
    }
    if (t <= t_max) out += line + "\n";
  }
  in.close();
  write_text_atomic(path, out);
}

std::vector<double> CsvTable::column(const std::string& name) const {
  for (std::size_t c = 0; c < columns.size(); ++c) {
    if (columns[c] == name) {
      std::vector<double> out;
      out.reserve(rows.size());
      for (const auto& r : rows) out.push_back(r.at(c));
      return out;
    }
  }
  throw std::out_of_range("no column '" + name + "'");
}

CsvTable read_csv(const std::filesystem::path& path) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error("cannot read " + path.string());
  CsvTable t;
  std::string line;
  if (!std::getline(in, line)) throw std::runtime_error(path.string() + ": empty file, expected a header row");
  {
    std::stringstream ss(line);
    std::string c;
    while (std::getline(ss, c, ',')) t.columns.push_back(c);
  }
  int lineno = 1;
  while (std::getline(in, line)) {
    ++lineno;
    if (line.empty()) continue;
    std::vector<double> r;
    std::stringstream ss(line);
    std::string c;
    while (std::getline(ss, c, ',')) {
      try {
        r.push_back(std::stod(c));
      } catch (const std::exception&) {
        throw std::runtime_error(path.string() + ":" + std::to_string(lineno) + ": not a number: '" + c + "'");
      }
    }
    if (r.size() != t.columns.size()) {
      throw std::runtime_error(path.string() + ":" + std::to_string(lineno) + ": " + std::to_string(r.size()) +
                               " values for " + std::to_string(t.columns.size()) + " columns");
    }
    t.rows.push_back(std::move(r));
  }
  return t;
}

}  // namespace rbc::io

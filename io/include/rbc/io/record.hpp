#pragma once
/// \file
/// \brief A flat record of named arrays and scalars in one HDF5 file: the
/// storage behind checkpoints. Written atomically (temporary file, rename).

#include <Eigen/Core>

#include <cmath>
#include <filesystem>
#include <limits>
#include <map>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <type_traits>
#include <vector>

namespace rbc::io {

struct Record {
  std::map<std::string, std::vector<double>> reals;
  std::map<std::string, std::vector<long long>> integers;
  std::map<std::string, double> scalars;
  std::map<std::string, std::string> texts;
  /// Text attributes of the file's root (what wrote it: method, case text), for
  /// readers of the file; written, not read back. The version and commit are always added.
  std::map<std::string, std::string> attributes;

  /// Accessors that throw std::runtime_error naming the missing entry.
  [[nodiscard]] const std::vector<double>& real(const std::string& name) const;
  [[nodiscard]] const std::vector<long long>& integer(const std::string& name) const;
  [[nodiscard]] double scalar(const std::string& name) const;
  [[nodiscard]] const std::string& text(const std::string& name) const;
};

/// \brief Writes the record to `path` (via `path`.tmp and a rename). Every dataset carries
/// a `units` attribute: "SI" for reals and scalars (a state is stored in SI units), "1" for
/// integers, "text" for texts.
void write_record_atomic(const std::filesystem::path& path, const Record& r);
/// \brief Reads a record; throws std::runtime_error naming the file if it is
/// missing, damaged (record_image_problem), or not a record. The file's bytes
/// are checked before HDF5 parses any of them.
[[nodiscard]] Record read_record(const std::filesystem::path& path);

/// \brief What is wrong with the bytes of a record file, or nothing. A record
/// starts with a 512-byte header HDF5 leaves alone (its userblock): "rbcflow
/// record 1", the size of the HDF5 image after it and its FNV-1a 64 hash. A
/// file cut short, extended, or with any byte changed fails here, so a damaged
/// checkpoint never reaches the HDF5 parser (which is not written for hostile
/// input). Never throws; for any input.
[[nodiscard]] std::optional<std::string> record_image_problem(std::string_view bytes);

/// \brief A record from the bytes of a record file (as read_record; `name` is
/// the file's name in messages).
[[nodiscard]] Record parse_record(std::string_view bytes, const std::string& name);

/// \brief One text entry of a record, read without the rest of the file;
/// throws std::runtime_error naming the file and the entry.
[[nodiscard]] std::string read_record_text(const std::filesystem::path& path, const std::string& name);

/// \brief Points (2 × n, column-major) as a record array, and back.
[[nodiscard]] std::vector<double> flatten(const Eigen::Matrix2Xd& x);
[[nodiscard]] Eigen::Matrix2Xd unflatten(const std::vector<double>& v);

/// \brief Stores the fields of a state struct in a record. A state is
/// described once, by a function `describe(state, visit)` that calls
/// `visit("name", member)` for every member; `RecordWriter` and `RecordReader`
/// are the two visitors, so saving and restoring cannot drift apart.
/// Scalars (floating, integral, bool, enums) go to `scalars`, arrays of
/// doubles and point sets to `reals`, integral or enum arrays to `integers`.
class RecordWriter {
 public:
  explicit RecordWriter(Record& r) : r_(r) {}
  template <class T>
  void operator()(const std::string& name, const T& v) {
    if constexpr (std::is_enum_v<T> || std::is_arithmetic_v<T>) {
      r_.scalars[name] = static_cast<double>(v);
    } else if constexpr (std::is_same_v<T, std::vector<double>>) {
      r_.reals[name] = v;
    } else if constexpr (std::is_same_v<T, Eigen::Matrix2Xd>) {
      r_.reals[name] = flatten(v);
    } else {
      std::vector<long long>& out = r_.integers[name];
      out.clear();
      for (const auto& e : v) out.push_back(static_cast<long long>(e));
    }
  }

 private:
  Record& r_;
};

/// \brief The reading visitor (see RecordWriter); throws std::runtime_error
/// naming a missing entry, or one whose value does not fit its member (a
/// non-integer or out-of-range count, an odd-length point array).
class RecordReader {
 public:
  explicit RecordReader(const Record& r) : r_(r) {}
  template <class T>
  void operator()(const std::string& name, T& v) const {
    if constexpr (std::is_enum_v<T>) {
      v = static_cast<T>(whole<std::underlying_type_t<T>>(name, r_.scalar(name)));
    } else if constexpr (std::is_floating_point_v<T>) {
      v = static_cast<T>(r_.scalar(name));
    } else if constexpr (std::is_arithmetic_v<T>) {
      v = whole<T>(name, r_.scalar(name));
    } else if constexpr (std::is_same_v<T, std::vector<double>>) {
      v = r_.real(name);
    } else if constexpr (std::is_same_v<T, Eigen::Matrix2Xd>) {
      const std::vector<double>& a = r_.real(name);
      if (a.size() % 2 != 0) throw std::runtime_error("entry '" + name + "' is not a list of points (odd length)");
      v = unflatten(a);
    } else {
      using E = typename T::value_type;
      using U = typename std::conditional_t<std::is_enum_v<E>, std::underlying_type<E>, std::type_identity<E>>::type;
      v.clear();
      for (const long long e : r_.integer(name)) {
        if (e < static_cast<long long>(std::numeric_limits<U>::min()) ||
            e > static_cast<long long>(std::numeric_limits<U>::max())) {
          throw std::runtime_error("entry '" + name + "' holds a value out of range");
        }
        v.push_back(static_cast<E>(e));
      }
    }
  }

 private:
  // A scalar stored as a double, read into an integer member: whole and in range.
  template <class I>
  static I whole(const std::string& name, double d) {
    // The bounds as doubles, exact: [lowest, max + 1) (2^63 for long, where max itself rounds up).
    const double lo = static_cast<double>(std::numeric_limits<I>::lowest());
    const double hi = std::is_signed_v<I> ? -lo : static_cast<double>(std::numeric_limits<I>::max()) + 1.0;
    if (!(d == std::floor(d) && d >= lo && d < hi)) {
      throw std::runtime_error("entry '" + name + "' is not a whole number in range");
    }
    return static_cast<I>(d);
  }
  const Record& r_;
};

/// \brief FNV-1a 64-bit hash of a text, as 16 hex digits (stable across builds).
[[nodiscard]] std::string fingerprint(const std::string& text);

}  // namespace rbc::io

#pragma once
/// \file
/// \brief The case reader: TOML case file (+ command-line overrides) → checked Scene.

#include <rbc/cases/scene.hpp>

#include <filesystem>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

namespace rbc::cases {

/// \brief Bad input: names the file, the line, the key and what was expected.
class CaseError : public std::runtime_error {
 public:
  CaseError(std::string file, int line, std::string key, const std::string& message);
  [[nodiscard]] const std::string& file() const { return file_; }
  [[nodiscard]] int line() const { return line_; }
  [[nodiscard]] const std::string& key() const { return key_; }

 private:
  std::string file_;
  int line_;
  std::string key_;
};

/// \brief Reads and checks a case file; `overrides` are "key=value" as given to --set.
/// Throws CaseError on any bad input.
[[nodiscard]] Scene read_case(const std::filesystem::path& file, const std::vector<std::string>& overrides = {});

/// \brief Same as read_case, from TOML text; `name` is used in messages.
[[nodiscard]] Scene read_case_text(std::string_view toml_text, std::string_view name,
                                   const std::vector<std::string>& overrides = {});

/// \brief The scene as a complete case file (every key, SI values with units):
/// the `case.used.toml` a run writes next to its results. Reading it back gives
/// the same scene.
[[nodiscard]] std::string to_case_toml(const Scene& scene);

/// \brief Which of a study's values `text` names (`rbcflow run --value`): a
/// value written exactly so, else an index from 0, else a quantity equal to
/// a value (to 1e-12 relative; a bare number is SI, so "5e-9" names
/// "5e-9 J/m", and so does "5 nJ/m"). std::nullopt if none does.
[[nodiscard]] std::optional<std::size_t> study_value_index(const StudyParams& study, std::string_view text);

/// \brief A numeric key's limits as the key table holds them (for tests that
/// try every key at its extremes).
struct NumericKey {
  std::string key;
  bool integer = false;
  std::optional<double> min, max;  ///< SI
  bool min_exclusive = false;
};
[[nodiscard]] std::vector<NumericKey> numeric_keys();

/// \brief Markdown reference of every key (unit, default, meaning), generated
/// from the same table the reader checks against.
[[nodiscard]] std::string case_reference_markdown();

}  // namespace rbc::cases

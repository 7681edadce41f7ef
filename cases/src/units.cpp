#include <rbc/cases/units.hpp>

#include <array>
#include <cctype>
#include <charconv>
#include <cmath>
#include <string>

namespace rbc::cases {

namespace {

struct UnitDef {
  std::string_view symbol;
  double factor;  // to SI
  Dimension dim;
};

// Base and derived units accepted after an optional SI prefix.
constexpr std::array<UnitDef, 10> kUnits{{
    {"m", 1.0, dim::length},
    {"g", 1e-3, {0, 1, 0}},
    {"s", 1.0, dim::time},
    {"Pa", 1.0, dim::pressure},
    {"N", 1.0, {1, 1, -2}},
    {"J", 1.0, {2, 1, -2}},
    {"W", 1.0, {2, 1, -3}},
    {"L", 1e-3, {3, 0, 0}},
    {"Hz", 1.0, {0, 0, -1}},
    {"min", 60.0, dim::time},
}};

struct Prefix {
  std::string_view symbol;
  double factor;
};
constexpr std::array<Prefix, 11> kPrefixes{{
    {"p", 1e-12}, {"n", 1e-9}, {"u", 1e-6}, {"\xC2\xB5", 1e-6}, {"\xCE\xBC", 1e-6},  // u, µ (micro), μ (mu)
    {"m", 1e-3}, {"c", 1e-2}, {"d", 1e-1}, {"k", 1e3}, {"M", 1e6}, {"G", 1e9},
}};

// One unit symbol with optional prefix, e.g. "um", "mPa", "kg".
bool lookup(std::string_view sym, double& factor, Dimension& d) {
  for (const auto& u : kUnits) {
    if (sym == u.symbol) {
      factor = u.factor;
      d = u.dim;
      return true;
    }
  }
  for (const auto& p : kPrefixes) {
    if (sym.size() > p.symbol.size() && sym.substr(0, p.symbol.size()) == p.symbol) {
      const auto rest = sym.substr(p.symbol.size());
      for (const auto& u : kUnits) {
        if (rest == u.symbol && u.symbol != "min") {
          factor = p.factor * u.factor;
          d = u.dim;
          return true;
        }
      }
    }
  }
  return false;
}

Dimension scaled(const Dimension& d, int k) { return {d.length * k, d.mass * k, d.time * k}; }
Dimension add(const Dimension& a, const Dimension& b) {
  return {a.length + b.length, a.mass + b.mass, a.time + b.time};
}

bool is_unit_char(unsigned char c) { return std::isalpha(c) != 0 || c >= 0x80; }

}  // namespace

Quantity parse_quantity(std::string_view text) {
  const std::string original(text);
  auto trim = [](std::string_view s) {
    while (!s.empty() && std::isspace(static_cast<unsigned char>(s.front()))) s.remove_prefix(1);
    while (!s.empty() && std::isspace(static_cast<unsigned char>(s.back()))) s.remove_suffix(1);
    return s;
  };
  text = trim(text);
  if (text.empty()) throw UnitError("empty value: expected a number with an optional unit, e.g. \"2.8 um\"");

  double number = 0.0;
  const auto* begin = text.data();
  const auto* end = text.data() + text.size();
  const auto res = std::from_chars(begin, end, number);
  if (res.ec != std::errc() || res.ptr == begin) {
    throw UnitError("\"" + original + "\" does not start with a number (expected e.g. \"2.8 um\")");
  }
  if (!std::isfinite(number)) throw UnitError("\"" + original + "\" is not a finite number");
  std::string_view rest = trim(std::string_view(res.ptr, static_cast<std::size_t>(end - res.ptr)));

  double factor = 1.0;
  Dimension d = dim::none;
  int sign = 1;  // +1 numerator, −1 after '/'
  bool expect_factor = !rest.empty();
  while (!rest.empty()) {
    const char c = rest.front();
    if (c == ' ' || c == '*' || c == '.' || rest.starts_with("\xC2\xB7")) {  // separators, incl. '·'
      rest.remove_prefix(rest.starts_with("\xC2\xB7") ? 2 : 1);
      continue;
    }
    if (c == '/') {
      sign = -1;
      rest.remove_prefix(1);
      expect_factor = true;
      continue;
    }
    std::size_t n = 0;
    while (n < rest.size() && is_unit_char(static_cast<unsigned char>(rest[n])) &&
           !(rest.substr(n).starts_with("\xC2\xB7"))) {
      ++n;
    }
    if (n == 0) throw UnitError("unexpected character '" + std::string(1, c) + "' in unit of \"" + original + "\"");
    const std::string_view sym = rest.substr(0, n);
    rest.remove_prefix(n);
    double f = 1.0;
    Dimension ud;
    if (!lookup(sym, f, ud)) {
      throw UnitError("unknown unit \"" + std::string(sym) + "\" in \"" + original +
                      "\" (known: m, g, s, Pa, N, J, W, L, Hz, min, with prefixes p n u/µ m c d k M G)");
    }
    int power = 1;
    if (!rest.empty() && (rest.front() == '^' || rest.front() == '-' || std::isdigit(static_cast<unsigned char>(rest.front())))) {
      if (rest.front() == '^') rest.remove_prefix(1);
      const auto pr = std::from_chars(rest.data(), rest.data() + rest.size(), power);
      if (pr.ec != std::errc()) throw UnitError("bad exponent after \"" + std::string(sym) + "\" in \"" + original + "\"");
      if (power < -12 || power > 12) {
        throw UnitError("exponent " + std::to_string(power) + " after \"" + std::string(sym) + "\" in \"" + original +
                        "\" is out of range (-12..12)");
      }
      rest.remove_prefix(static_cast<std::size_t>(pr.ptr - rest.data()));
    }
    const int k = sign * power;
    factor *= std::pow(f, k);
    d = add(d, scaled(ud, k));
    sign = 1;
    expect_factor = false;
  }
  if (expect_factor) throw UnitError("unit of \"" + original + "\" ends with '/' (expected a unit after it)");
  return {number * factor, d};
}

std::string to_string(const Dimension& d) {
  if (d == dim::none) return "1";
  std::string s;
  auto part = [&](const char* sym, int e) {
    if (e == 0) return;
    if (!s.empty()) s += ' ';
    s += sym;
    if (e != 1) s += "^" + std::to_string(e);
  };
  part("kg", d.mass);
  part("m", d.length);
  part("s", d.time);
  return s;
}

}  // namespace rbc::cases

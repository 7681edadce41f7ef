#include <rbc/cases/units.hpp>

#include <array>
#include <cctype>
#include <charconv>
#include <cmath>
#include <cstdlib>
#include <optional>
#include <string>

namespace rbc::cases {

namespace {

// A unit's factor to SI as residual · 10^exp10: the power of ten is kept as
// an integer so that "9.8 um" reads as the decimal 9.8e-6 (the double nearest
// to it, the same as the literal), and a value written back in its unit reads
// back bit for bit.
struct UnitDef {
  std::string_view symbol;
  int exp10;
  double residual;
  Dimension dim;
};

// Base and derived units accepted after an optional SI prefix.
constexpr std::array<UnitDef, 10> kUnits{{
    {"m", 0, 1.0, dim::length},
    {"g", -3, 1.0, {0, 1, 0}},
    {"s", 0, 1.0, dim::time},
    {"Pa", 0, 1.0, dim::pressure},
    {"N", 0, 1.0, {1, 1, -2}},
    {"J", 0, 1.0, {2, 1, -2}},
    {"W", 0, 1.0, {2, 1, -3}},
    {"L", -3, 1.0, {3, 0, 0}},
    {"Hz", 0, 1.0, {0, 0, -1}},
    {"min", 0, 60.0, dim::time},
}};

struct Prefix {
  std::string_view symbol;
  int exp10;
};
constexpr std::array<Prefix, 11> kPrefixes{{
    {"p", -12},
    {"n", -9},
    {"u", -6},
    {"\xC2\xB5", -6},
    {"\xCE\xBC", -6},  // u, µ (micro), μ (mu)
    {"m", -3},
    {"c", -2},
    {"d", -1},
    {"k", 3},
    {"M", 6},
    {"G", 9},
}};

// One unit symbol with optional prefix, e.g. "um", "mPa", "kg".
bool lookup(std::string_view sym, int& exp10, double& residual, Dimension& d) {
  for (const auto& u : kUnits) {
    if (sym == u.symbol) {
      exp10 = u.exp10;
      residual = u.residual;
      d = u.dim;
      return true;
    }
  }
  for (const auto& p : kPrefixes) {
    if (sym.size() > p.symbol.size() && sym.substr(0, p.symbol.size()) == p.symbol) {
      const auto rest = sym.substr(p.symbol.size());
      for (const auto& u : kUnits) {
        if (rest == u.symbol && u.symbol != "min") {
          exp10 = p.exp10 + u.exp10;
          residual = u.residual;
          d = u.dim;
          return true;
        }
      }
    }
  }
  return false;
}

// The decimal number `text` (as from_chars reads it) times 10^shift, rounded
// once: the mantissa keeps its digits and only the exponent moves.
std::optional<double> shifted_decimal(std::string_view text, long shift) {
  const auto e = text.find_first_of("eE");
  long exp = 0;
  if (e != std::string_view::npos) {
    const char* first = text.data() + e + 1;
    if (first != text.data() + text.size() && *first == '+') ++first;  // from_chars takes no '+'
    const auto r = std::from_chars(first, text.data() + text.size(), exp);
    if (r.ec != std::errc()) return std::nullopt;
    text = text.substr(0, e);
  }
  if (std::abs(exp) > 100000 || std::abs(shift) > 100000) return std::nullopt;
  const std::string s = std::string(text) + "e" + std::to_string(exp + shift);
  double x = 0.0;
  const auto r = std::from_chars(s.data(), s.data() + s.size(), x);
  if (r.ec != std::errc() || r.ptr != s.data() + s.size()) return std::nullopt;
  return x;
}

Dimension scaled(const Dimension& d, int k) { return {d.length * k, d.mass * k, d.time * k}; }
Dimension add(const Dimension& a, const Dimension& b) {
  return {a.length + b.length, a.mass + b.mass, a.time + b.time};
}

bool is_unit_char(unsigned char c) { return std::isalpha(c) != 0 || c >= 0x80; }

// A unit expression ("um", "Pa/m", "kg m^-3", or empty): its factor to SI as
// residual · 10^exp10, and its dimension. `original` is the whole value, for messages.
struct UnitScale {
  long exp10 = 0;
  double residual = 1.0;
  Dimension dim = dim::none;
};

UnitScale parse_unit(std::string_view rest, const std::string& original) {
  UnitScale u;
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
    int ue = 0;
    double ur = 1.0;
    Dimension ud;
    if (!lookup(sym, ue, ur, ud)) {
      throw UnitError("unknown unit \"" + std::string(sym) + "\" in \"" + original +
                      "\" (known: m, g, s, Pa, N, J, W, L, Hz, min, with prefixes p n u/µ m c d k M G)");
    }
    int power = 1;
    if (!rest.empty() &&
        (rest.front() == '^' || rest.front() == '-' || std::isdigit(static_cast<unsigned char>(rest.front())))) {
      if (rest.front() == '^') rest.remove_prefix(1);
      const auto pr = std::from_chars(rest.data(), rest.data() + rest.size(), power);
      if (pr.ec != std::errc())
        throw UnitError("bad exponent after \"" + std::string(sym) + "\" in \"" + original + "\"");
      if (power < -12 || power > 12) {
        throw UnitError("exponent " + std::to_string(power) + " after \"" + std::string(sym) + "\" in \"" + original +
                        "\" is out of range (-12..12)");
      }
      rest.remove_prefix(static_cast<std::size_t>(pr.ptr - rest.data()));
    }
    const int k = sign * power;
    u.exp10 += static_cast<long>(k) * ue;
    u.residual *= std::pow(ur, k);
    u.dim = add(u.dim, scaled(ud, k));
    sign = 1;
    expect_factor = false;
  }
  if (expect_factor) throw UnitError("unit of \"" + original + "\" ends with '/' (expected a unit after it)");
  return u;
}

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
  const std::string_view number_text(begin, static_cast<std::size_t>(res.ptr - begin));
  std::string_view rest = trim(std::string_view(res.ptr, static_cast<std::size_t>(end - res.ptr)));

  const UnitScale u = parse_unit(rest, original);
  const std::optional<double> scaled_number = shifted_decimal(number_text, u.exp10);
  const double value = scaled_number ? *scaled_number : number * std::pow(10.0, static_cast<double>(u.exp10));
  return {value * u.residual, u.dim};
}

std::string format_quantity(double si_value, std::string_view unit) {
  const UnitScale u = parse_unit(unit, std::string(unit));
  const double x = si_value / u.residual;  // exact for the powers of ten (residual 1)
  char buf[64];
  if (!std::isfinite(x) || x == 0.0) {
    const auto r = std::to_chars(buf, buf + sizeof buf, x);
    return std::string(buf, r.ptr) + " " + std::string(unit);
  }
  // Shortest digits that read back as x, then the decimal exponent moved by the unit's.
  const auto r = std::to_chars(buf, buf + sizeof buf, x, std::chars_format::scientific);
  std::string mant(buf, r.ptr);
  const auto epos = mant.find('e');
  const long e = std::stol(mant.substr(epos + 1)) - u.exp10;
  mant.resize(epos);
  std::string sign;
  if (mant.front() == '-') {
    sign = "-";
    mant.erase(0, 1);
  }
  std::string digits;
  for (const char ch : mant) {
    if (ch != '.') digits += ch;
  }
  std::string out;
  if (e < -4 || e > 15) {
    out = digits.substr(0, 1) + (digits.size() > 1 ? "." + digits.substr(1) : "") + "e" + std::to_string(e);
  } else {
    const long point = e + 1;  // digits before the decimal point
    const auto n = static_cast<long>(digits.size());
    if (point <= 0) {
      out = "0." + std::string(static_cast<std::size_t>(-point), '0') + digits;
    } else if (point >= n) {
      out = digits + std::string(static_cast<std::size_t>(point - n), '0');
    } else {
      out = digits.substr(0, static_cast<std::size_t>(point)) + "." + digits.substr(static_cast<std::size_t>(point));
    }
  }
  return sign + out + " " + std::string(unit);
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

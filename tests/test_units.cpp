// Units: parsing, SI conversion and dimension checking.
#include <rbc/cases/units.hpp>

#include <gtest/gtest.h>

#include <cmath>
#include <string>

namespace rbc::cases {
namespace {

void expect_quantity(const char* text, double si, Dimension d) {
  const Quantity q = parse_quantity(text);
  EXPECT_NEAR(q.value, si, 1e-12 * std::abs(si)) << text;
  EXPECT_EQ(q.dimension, d) << text << " gave " << to_string(q.dimension);
}

TEST(Units, ParsesTheCaseFileQuantities) {
  expect_quantity("2.8 um", 2.8e-6, dim::length);
  expect_quantity("2.8 µm", 2.8e-6, dim::length);
  expect_quantity("0.85 ms", 0.85e-3, dim::time);
  expect_quantity("1e7 Pa/m", 1e7, dim::pressure_gradient);
  expect_quantity("5e-10 J/m", 5e-10, dim::energy_per_depth);
  expect_quantity("1000 kg/m^3", 1000.0, dim::density);
  expect_quantity("1e-3 Pa s", 1e-3, dim::viscosity);
  expect_quantity("1 mPa*s", 1e-3, dim::viscosity);
  expect_quantity("1 mPa·s", 1e-3, dim::viscosity);
  expect_quantity("13.5 um^2", 13.5e-12, dim::area);
  expect_quantity("0.12 m/s", 0.12, dim::velocity);
  expect_quantity("3 m s^-1", 3.0, dim::velocity);
  expect_quantity("1 g/cm3", 1000.0, dim::density);
  expect_quantity("42", 42.0, dim::none);
  expect_quantity("  7 nm  ", 7e-9, dim::length);
}

TEST(Units, RejectsMalformedInput) {
  EXPECT_THROW((void)parse_quantity(""), UnitError);
  EXPECT_THROW((void)parse_quantity("um"), UnitError);
  EXPECT_THROW((void)parse_quantity("2.8 furlongs"), UnitError);
  EXPECT_THROW((void)parse_quantity("2.8 m/"), UnitError);
  EXPECT_THROW((void)parse_quantity("2.8 m^x"), UnitError);
  EXPECT_THROW((void)parse_quantity("2.8 m$"), UnitError);
  // Found by the fuzzer: an exponent whose dimension arithmetic overflowed int.
  EXPECT_THROW((void)parse_quantity("4 Pa001314437245"), UnitError);
  EXPECT_DOUBLE_EQ(parse_quantity("2 um^2").value, 2e-12);
}

// A value written in its unit must read back as the same double: a run
// restarted from its case.used.toml (or resumed) has to be the same run.
// These comparisons are exact on purpose.
TEST(Units, DecimalValuesReadAsTheirLiteralAndWriteBackBitForBit) {
  EXPECT_EQ(parse_quantity("9.8 um").value, 9.8e-6);
  EXPECT_EQ(parse_quantity("0.85 ms").value, 0.85e-3);
  EXPECT_EQ(parse_quantity("19.6 um").value, 19.6e-6);
  EXPECT_EQ(parse_quantity("1e-3 ms").value, 1e-6);
  EXPECT_EQ(parse_quantity("0.001 ms").value, 1e-6);
  EXPECT_EQ(parse_quantity("13.5 um^2").value, 13.5e-12);
  EXPECT_EQ(parse_quantity("1e+7 Pa/m").value, 1e7);
  EXPECT_EQ(format_quantity(9.8e-6, "um"), "9.8 um");
  EXPECT_EQ(format_quantity(1e-6, "ms"), "0.001 ms");
  EXPECT_EQ(format_quantity(5e-8, "J/m"), "5e-8 J/m");
  EXPECT_EQ(format_quantity(-2.5e-3, "m/s"), "-0.0025 m/s");
  EXPECT_EQ(format_quantity(45e-6, "um"), "45 um");
  unsigned long long state = 12345;  // a fixed-seed LCG: the same values every run
  auto next = [&] {
    state = state * 6364136223846793005ULL + 1442695040888963407ULL;
    return static_cast<double>(state >> 11) / 9007199254740992.0;  // [0, 1)
  };
  for (const char* unit : {"um", "ms", "Pa/m", "J/m", "kg/m^3", "Pa s", "m/s", "nm"}) {
    const double scale = parse_quantity(std::string("1 ") + unit).value;
    for (int i = 0; i < 2000; ++i) {
      const double x = scale * std::pow(10.0, 6.0 * next() - 3.0) * (next() < 0.5 ? -1.0 : 1.0);
      const std::string text = format_quantity(x, unit);
      EXPECT_EQ(parse_quantity(text).value, x) << text;
    }
  }
}

}  // namespace
}  // namespace rbc::cases

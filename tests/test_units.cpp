// Units: parsing, SI conversion and dimension checking.
#include <rbc/cases/units.hpp>

#include <gtest/gtest.h>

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

}  // namespace
}  // namespace rbc::cases

// libFuzzer target for the checkpoint reader: what `rbcflow run --resume` does
// with a damaged or edited checkpoint.h5 must be a refusal (an exception that
// becomes "error: <file>: <why>", exit 1) or a state that steps on, never a
// crash, a hang or undefined behaviour (built with ASan + UBSan).
//
// Two kinds of input:
//  - bytes that start like a file ("rbcflow record" or the HDF5 signature):
//    the file's bytes, checked by io::record_image_problem before HDF5 parses
//    any of them, then read and restored like a checkpoint;
//  - anything else: edits of a real checkpoint of a small SPH scene with a
//    cell (tests/fuzz/README.md): each 12-byte group names an entry, an
//    element and a value (set, resize, drop, NaN, infinity, huge), and the
//    edited record is loaded, validated, restored and stepped (a blow-up then
//    is the solver's check() to report, as in a run).
#include <rbc/cases/reader.hpp>
#include <rbc/io/record.hpp>
#include <rbc/run/checkpoint.hpp>
#include <rbc/sph/simulation.hpp>

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <iterator>
#include <limits>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

namespace {

// A straight 8 um channel with the cell, dx = 0.4 um: 546 moving particles.
constexpr std::string_view kCase = R"([case]
name = "fuzz_checkpoint"
[geometry]
shape = "straight"
length = "8 um"
height_inlet = "9.8 um"
height_outlet = "9.8 um"
[membrane]
x0 = "4 um"
[time]
end = "0.01 ms"
[output]
fields = false
plots = false
[sph]
spacing = "0.4 um"
threads = 1
)";

constexpr const char* kFormat = "rbcflow-sph-checkpoint";

struct Fixture {
  rbc::cases::Scene scene = rbc::cases::read_case_text(kCase, "fuzz_checkpoint.toml");
  std::unique_ptr<rbc::sph::Simulation> sim = std::make_unique<rbc::sph::Simulation>(scene);
  std::string case_text = rbc::cases::to_case_toml(scene);
  rbc::io::Record seed;
  std::vector<std::string> reals, integers, scalars;  // the seed's entries, in order
  Fixture() {
    for (int i = 0; i < 5; ++i) sim->step();
    sim->state().save(seed);
    rbc::run::stamp(seed, kFormat, 1.0, case_text);
    rbc::run::put(seed, rbc::run::OutputCursor{1e-5, 1e-4, 0, false, true});
    for (const auto& [k, v] : seed.reals) reals.push_back(k);
    for (const auto& [k, v] : seed.integers) integers.push_back(k);
    for (const auto& [k, v] : seed.scalars) scalars.push_back(k);
  }
};

Fixture& fixture() {
  static Fixture f;
  return f;
}

long g_resumed = 0, g_refused = 0;  // printed at exit with RBC_FUZZ_STATS=1

// Loads, validates and restores a record as the driver does; an accepted state
// is stepped a few times, stopping at the first failure the solver reports.
void resume(const rbc::io::Record& r) {
  Fixture& f = fixture();
  try {
    rbc::run::check_stamp(r, kFormat, 1.0, f.case_text, "fuzz.h5");
    (void)rbc::run::get_cursor(r);
    const rbc::sph::SimulationState s = rbc::sph::SimulationState::load(r);
    f.sim->restore(s);
  } catch (const std::exception& e) {
    if (g_refused++ == 0 && std::getenv("RBC_FUZZ_STATS") != nullptr)
      std::fprintf(stderr, "first refusal: %s\n", e.what());
    return;  // refused, with a message: the expected outcome for a damaged file
  }
  ++g_resumed;
  for (int i = 0; i < 3; ++i) {
    f.sim->step();
    if (f.sim->check()) break;
  }
}

template <class T>
T take(std::string_view& in) {
  T v{};
  const std::size_t n = std::min(sizeof(T), in.size());
  std::memcpy(&v, in.data(), n);
  in.remove_prefix(n);
  return v;
}

double special(std::uint8_t k, double v) {
  switch (k % 8) {
    case 0:
      return std::numeric_limits<double>::quiet_NaN();
    case 1:
      return std::numeric_limits<double>::infinity();
    case 2:
      return -1.0;
    case 3:
      return 1e300;
    case 4:
      return 0.0;
    case 5:
      return v * 1.0000001;  // a nudge: still a plausible state
    case 6:
      return -v;
    default:
      return v + 1.0;
  }
}

void edit(rbc::io::Record& r, std::string_view in) {
  const Fixture& f = fixture();
  for (int ops = 0; in.size() >= 2 && ops < 16; ++ops) {
    const auto op = take<std::uint8_t>(in);
    const auto which = take<std::uint8_t>(in);
    const auto where = take<std::uint16_t>(in);
    const auto bits = take<std::uint64_t>(in);
    double value;
    std::memcpy(&value, &bits, sizeof value);
    switch (op % 7) {
      case 0: {  // a real array element: a special value
        auto& a = r.reals[f.reals[which % f.reals.size()]];
        if (!a.empty()) a[where % a.size()] = special(static_cast<std::uint8_t>(bits), a[where % a.size()]);
        break;
      }
      case 1: {  // a real array element: any bit pattern
        auto& a = r.reals[f.reals[which % f.reals.size()]];
        if (!a.empty()) a[where % a.size()] = value;
        break;
      }
      case 2: {  // an integer array element (kinds, ids, neighbour lists)
        auto& a = r.integers[f.integers[which % f.integers.size()]];
        if (!a.empty()) {
          const auto k = where % a.size();
          const auto step = static_cast<unsigned long long>(static_cast<std::int8_t>(bits >> 8));
          a[k] = (bits & 1) != 0 ? static_cast<long long>(bits >> 1)
                                 : static_cast<long long>(static_cast<unsigned long long>(a[k]) + step);  // wraps
        }
        break;
      }
      case 3: {  // a scalar (time, steps, the step, the cursor, the format version)
        double& s = r.scalars[f.scalars[which % f.scalars.size()]];
        s = (bits & 1) != 0 ? value : special(static_cast<std::uint8_t>(bits >> 8), s);
        break;
      }
      case 4: {  // an array cut or lengthened
        if ((which & 1) != 0) {
          auto& a = r.reals[f.reals[(which >> 1) % f.reals.size()]];
          a.resize(where % (a.size() + 2));
        } else {
          auto& a = r.integers[f.integers[(which >> 1) % f.integers.size()]];
          a.resize(where % (a.size() + 2));
        }
        break;
      }
      case 5:  // an entry missing
        if ((which & 1) != 0)
          r.reals.erase(f.reals[(which >> 1) % f.reals.size()]);
        else
          r.scalars.erase(f.scalars[(which >> 1) % f.scalars.size()]);
        break;
      default:  // a text changed (format, case fingerprint)
        if (!r.texts.empty()) {
          auto it = r.texts.begin();
          std::advance(it, which % r.texts.size());
          if (!it->second.empty()) it->second[where % it->second.size()] = static_cast<char>(bits);
        }
        break;
    }
  }
}

}  // namespace

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  Fixture& f = fixture();
  if (std::getenv("RBC_FUZZ_STATS") != nullptr) {
    std::atexit([] { std::fprintf(stderr, "records resumed and stepped: %ld, refused: %ld\n", g_resumed, g_refused); });
  }
  // RBC_FUZZ_WRITE_SEED=DIR writes the corpus's file seeds: a small valid
  // record and the whole checkpoint of the scene (tests/fuzz/README.md).
  if (const char* dir = std::getenv("RBC_FUZZ_WRITE_SEED")) {
    rbc::io::Record small;
    rbc::run::stamp(small, kFormat, 1.0, f.case_text);
    small.reals["x"] = {1.0, 2.0, 3.0};
    small.integers["kind"] = {0, 1, 2};
    small.scalars["time"] = 1e-6;
    rbc::io::write_record_atomic(std::string(dir) + "/record_small.h5", small);
    rbc::io::write_record_atomic(std::string(dir) + "/checkpoint_seed.h5", f.seed);
  }
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view bytes(reinterpret_cast<const char*>(data), size);
  if (bytes.starts_with("rbcflow record") || bytes.starts_with("\x89HDF")) {
    if (rbc::io::record_image_problem(bytes)) return 0;  // refused before HDF5 sees it
    try {
      resume(rbc::io::parse_record(bytes, "fuzz.h5"));
    } catch (const std::exception&) {
      // not a record: refused with a message
    }
    return 0;
  }
  rbc::io::Record r = fixture().seed;
  edit(r, bytes);
  resume(r);
  return 0;
}

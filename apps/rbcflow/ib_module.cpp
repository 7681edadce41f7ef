#include "ib_module.hpp"

#include <rbc/ib/module.hpp>

#include <dlfcn.h>

#include <filesystem>
#include <stdexcept>
#include <string>
#include <vector>

namespace rbc::app {

namespace {

const ib::ModuleEntryPoints& module() {
  static const ib::ModuleEntryPoints* table = [] {
    namespace fs = std::filesystem;
    std::error_code ec;
    const fs::path bin = fs::read_symlink("/proc/self/exe", ec).parent_path();
    const std::vector<fs::path> candidates{bin / ib::kModuleFile,
                                           (bin / RBC_IB_MODULE_FROM_BIN / ib::kModuleFile).lexically_normal()};
    std::string tried;
    for (const fs::path& file : candidates) {
      if (!fs::exists(file, ec)) {
        tried += "\n  " + file.string() + ": not there";
        continue;
      }
      void* handle = dlopen(file.c_str(), RTLD_NOW | RTLD_LOCAL);
      if (handle == nullptr) {
        tried += "\n  " + file.string() + ": " + dlerror();
        continue;
      }
      using Entry = const ib::ModuleEntryPoints* (*)();
      auto entry = reinterpret_cast<Entry>(dlsym(handle, ib::kModuleEntry));
      const ib::ModuleEntryPoints* t = entry != nullptr ? entry() : nullptr;
      const ib::ModuleEntryPoints expected;
      if (t == nullptr || t->abi != expected.abi || t->scene_size != expected.scene_size ||
          t->options_size != expected.options_size || t->result_size != expected.result_size) {
        tried += "\n  " + file.string() + ": from another build of rbcflow (its entry table does not match)";
        continue;  // the handle stays open: unloading a half-matching module is not worth the risk
      }
      return t;
    }
    throw std::runtime_error("the IB reference's module " + std::string(ib::kModuleFile) +
                             " could not be loaded; tried:" + tried +
                             "\n  (it is built and installed with rbcflow when deal.II was found)");
  }();
  return *table;
}

}  // namespace

run::RunResult ib_run(const cases::Scene& scene, const run::RunOptions& options) {
  return module().run(scene, options);
}

run::RunResult ib_run_alone(const cases::Scene& scene, const run::RunOptions& options) {
  return module().run_alone(scene, options);
}

void ib_initialise_mpi() { module().initialise_mpi(); }

}  // namespace rbc::app

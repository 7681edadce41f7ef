#pragma once
/// \file
/// \brief The IB reference as a module that rbcflow loads when a run needs it
/// (rbcflow_ib.so, dlopen): a process that runs only SPH, or only checks a
/// case, then never loads deal.II, PETSc, Trilinos and the ~150 shared
/// libraries they bring, whose symbol binding took 0.3 s of every start.
///
/// rbcflow exports its own symbols (CMake's ENABLE_EXPORTS), so the module's
/// references to the project's libraries (cases, io, run, membrane) bind to
/// the executable's copies: one copy of their state in the process.

#include <rbc/cases/scene.hpp>
#include <rbc/run/driver.hpp>

#include <cstddef>

namespace rbc::ib {

/// \brief Changed whenever the table below changes; with the sizes of the
/// types it passes, it lets rbcflow refuse a module from another build.
inline constexpr int kModuleAbi = 1;

/// \brief What the module gives rbcflow (rbc/ib/run.hpp documents each call).
struct ModuleEntryPoints {
  int abi = kModuleAbi;
  std::size_t scene_size = sizeof(cases::Scene);
  std::size_t options_size = sizeof(run::RunOptions);
  std::size_t result_size = sizeof(run::RunResult);
  run::RunResult (*run)(const cases::Scene&, const run::RunOptions&) = nullptr;
  run::RunResult (*run_alone)(const cases::Scene&, const run::RunOptions&) = nullptr;
  void (*initialise_mpi)() = nullptr;
};

/// \brief The module's file name, and the name of its one exported function.
inline constexpr const char* kModuleFile = "rbcflow_ib.so";
inline constexpr const char* kModuleEntry = "rbcflow_ib_module";

}  // namespace rbc::ib

/// \brief The module's entry: its table (static storage, never null).
extern "C" const rbc::ib::ModuleEntryPoints* rbcflow_ib_module();

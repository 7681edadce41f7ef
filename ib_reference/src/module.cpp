#include <rbc/ib/module.hpp>
#include <rbc/ib/run.hpp>

extern "C" const rbc::ib::ModuleEntryPoints* rbcflow_ib_module() {
  static const rbc::ib::ModuleEntryPoints table = [] {
    rbc::ib::ModuleEntryPoints t;
    t.run = &rbc::ib::run;
    t.run_alone = &rbc::ib::run_alone;
    t.initialise_mpi = &rbc::ib::initialise_mpi;
    return t;
  }();
  return &table;
}

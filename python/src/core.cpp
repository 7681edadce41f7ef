// rbcflow._core: the compiled part of the Python package (pybind11).
// The SPH simulation stepped from Python with its particle arrays as numpy
// views, the membrane library on node arrays, and the case reader; C++ errors
// arrive as the package's exceptions with the command line's message.
#include <rbc/cases/cell.hpp>
#include <rbc/cases/reader.hpp>
#include <rbc/membrane/membrane.hpp>
#include <rbc/membrane/metrics.hpp>
#include <rbc/membrane/rest_shape.hpp>
#include <rbc/sph/simulation.hpp>
#include <rbc/version.hpp>

#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <cstdint>
#include <string>
#include <vector>

namespace py = pybind11;
using namespace rbc;

namespace {

// A read-only numpy view of n values the simulation owns; `owner` (the Python
// Simulation) is kept alive as long as the view.
template <class T>
py::array view(const T* data, std::size_t n, py::handle owner) {
  py::array a(py::dtype::of<T>(), {static_cast<py::ssize_t>(n)}, {static_cast<py::ssize_t>(sizeof(T))}, data, owner);
  py::detail::array_proxy(a.ptr())->flags &= ~py::detail::npy_api::NPY_ARRAY_WRITEABLE_;
  return a;
}
template <class T>
py::array view(const std::vector<T>& v, py::handle owner) {
  return view(v.data(), v.size(), owner);
}

// (n, 2) numpy array <-> the membrane's 2 x n nodes.
membrane::Nodes to_nodes(const py::array_t<double, py::array::c_style | py::array::forcecast>& a) {
  if (a.ndim() != 2 || a.shape(1) != 2) throw py::value_error("nodes: expected an (n, 2) array of positions in m");
  membrane::Nodes x(2, a.shape(0));
  const auto r = a.unchecked<2>();
  for (py::ssize_t i = 0; i < a.shape(0); ++i) {
    x(0, i) = r(i, 0);
    x(1, i) = r(i, 1);
  }
  return x;
}

py::array_t<double> from_nodes(const membrane::Nodes& x) {
  py::array_t<double> a({static_cast<py::ssize_t>(x.cols()), static_cast<py::ssize_t>(2)});
  auto w = a.mutable_unchecked<2>();
  for (Eigen::Index i = 0; i < x.cols(); ++i) {
    w(i, 0) = x(0, i);
    w(i, 1) = x(1, i);
  }
  return a;
}

py::dict metrics_dict(const membrane::CellMetrics& m) {
  py::dict d;
  d["centroid_x_m"] = m.centroid.x();
  d["centroid_y_m"] = m.centroid.y();
  d["di"] = m.di;
  d["length_m"] = m.length;
  d["height_m"] = m.height;
  d["u_cell_mps"] = m.u_cell;
  d["area_m2"] = m.area;
  d["perimeter_m"] = m.perimeter;
  d["gap_m"] = m.gap;
  return d;
}

}  // namespace

PYBIND11_MODULE(_core, m) {
  m.doc() = "rbcflow's compiled core: SPH simulation, membrane library, case reader";

  // cases::CaseError -> rbcflow.CaseError (message, file, key, line as the command line gives them).
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const cases::CaseError& e) {
      py::object cls = py::module_::import("rbcflow._errors").attr("CaseError");
      py::object err = cls(std::string(e.what()));
      err.attr("file") = e.file();
      err.attr("key") = e.key().empty() ? py::object(py::none()) : py::object(py::str(e.key()));
      err.attr("line") = e.line();
      PyErr_SetObject(cls.ptr(), err.ptr());
    }
  });

  m.def(
      "version", [] { return std::string(version()); }, "the rbcflow version");
  m.def(
      "git_commit", [] { return std::string(git_commit()); }, "the git commit rbcflow was built from");

  py::class_<cases::Scene>(m, "Scene", "a case read and checked: every parameter in SI units")
      .def_readonly("name", &cases::Scene::name)
      .def_readonly("source_file", &cases::Scene::source_file)
      .def_property_readonly("has_cell", [](const cases::Scene& s) { return s.membrane.has_value(); })
      .def("__repr__", [](const cases::Scene& s) { return "rbcflow._core.Scene('" + s.name + "')"; });
  m.def(
      "read_case",
      [](const std::string& file, const std::vector<std::string>& overrides) {
        return cases::read_case(file, overrides);
      },
      py::arg("file"), py::arg("overrides") = std::vector<std::string>{},
      "reads a case file with KEY=VALUE overrides; raises rbcflow.CaseError");

  // ---- the membrane library -------------------------------------------------------
  py::class_<membrane::MembraneParameters>(m, "MembraneParameters", "MODEL.md section 1, SI units")
      .def(py::init<>())
      .def_readwrite("nodes", &membrane::MembraneParameters::nodes)
      .def_readwrite("kl", &membrane::MembraneParameters::kl)
      .def_readwrite("kb", &membrane::MembraneParameters::kb)
      .def_readwrite("ks", &membrane::MembraneParameters::ks)
      .def_readwrite("l0", &membrane::MembraneParameters::l0)
      .def_readwrite("area_target", &membrane::MembraneParameters::area_target);
  m.def(
      "membrane_parameters",
      [](const cases::Scene& s) {
        if (!s.membrane) throw py::value_error(s.source_file + ": the case has no [membrane] section");
        return cases::membrane_parameters(*s.membrane);
      },
      "the membrane parameters of a case's cell");
  py::class_<membrane::Membrane>(m, "Membrane", "the spring-network membrane: stretching, bending and area energies")
      .def(py::init<const membrane::MembraneParameters&>())
      .def_property_readonly("parameters", &membrane::Membrane::parameters)
      .def(
          "energy", [](const membrane::Membrane& mem, const py::array_t<double>& x) { return mem.energy(to_nodes(x)); },
          "total energy E_l + E_b + E_s (J/m) of an (n, 2) node array")
      .def(
          "forces",
          [](const membrane::Membrane& mem, const py::array_t<double>& x) {
            const membrane::Nodes nodes = to_nodes(x);
            membrane::Nodes f(2, nodes.cols());
            const membrane::ForceEvaluation e = mem.forces(nodes, f);
            py::dict energies;
            energies["stretching"] = e.stretching;
            energies["bending"] = e.bending;
            energies["area"] = e.area;
            return py::make_tuple(from_nodes(f), energies);
          },
          "(forces F_i = -dE/dx_i as an (n, 2) array in N/m, energies by term in J/m)");
  m.def(
      "relaxed_cell",
      [](const cases::Scene& s) {
        if (!s.membrane) throw py::value_error(s.source_file + ": the case has no [membrane] section");
        const membrane::RestShapeResult r = cases::relaxed_cell(*s.membrane);
        py::dict d;
        d["nodes"] = from_nodes(r.nodes);
        d["energy"] = r.energy;
        d["max_force"] = r.max_force;
        d["iterations"] = r.iterations;
        d["converged"] = r.converged;
        d["failure"] = r.failure;
        return d;
      },
      "the relaxed rest shape of a case's cell (FIRE), long axis along y, centroid at the origin");
  m.def(
      "cell_metrics",
      [](const py::array_t<double>& x) {
        const membrane::Nodes n = to_nodes(x);
        py::dict d;
        d["di"] = membrane::deformation_index(n);
        d["area_m2"] = membrane::area(n);
        d["perimeter_m"] = membrane::perimeter(n);
        d["length_m"] = membrane::length_x(n);
        d["height_m"] = membrane::height_y(n);
        const Eigen::Vector2d c = membrane::centroid(n);
        d["centroid_m"] = py::make_tuple(c.x(), c.y());
        return d;
      },
      "shape metrics of an (n, 2) node array: DI, area, perimeter, length, height, centroid");

  // ---- the SPH simulation --------------------------------------------------------------
  py::class_<sph::Simulation> sim(m, "Simulation",
                                  "the SPH solver on a case; particle arrays are read-only numpy views (no copy) "
                                  "whose order changes at neighbour-list rebuilds (id gives each particle's identity)");
  sim.def(py::init<const cases::Scene&>(), py::arg("scene"))
      .def("step", &sph::Simulation::step, "one adaptive step", py::call_guard<py::gil_scoped_release>())
      .def("advance_to", &sph::Simulation::advance_to, py::arg("t"), "steps until time t (s)",
           py::call_guard<py::gil_scoped_release>())
      .def_property_readonly("time", &sph::Simulation::time)
      .def_property_readonly("steps", &sph::Simulation::steps)
      .def_property_readonly("dt", [](const sph::Simulation& s) { return s.last_step().dt; })
      .def_property_readonly("moving_count", &sph::Simulation::moving_count)
      .def_property_readonly("wall_count", &sph::Simulation::wall_count)
      .def_property_readonly(
          "id", [](py::object self) { return view(self.cast<const sph::Simulation&>().particles().id, self); })
      .def_property_readonly(
          "kind",
          [](py::object self) {
            const auto& k = self.cast<const sph::Simulation&>().particles().kind;
            static_assert(sizeof(sph::Kind) == sizeof(std::uint8_t));
            return view(reinterpret_cast<const std::uint8_t*>(k.data()), k.size(), self);
          },
          "0 plasma, 1 cytoplasm, 2 membrane, 3 wall")
      .def(
          "diagnostics",
          [](const sph::Simulation& s) {
            const sph::FlowDiagnostics d = s.diagnostics();
            py::dict out;
            out["u_max_mps"] = d.u_max;
            out["u_mean_mps"] = d.u_mean;
            out["kinetic_energy"] = d.kinetic_energy;
            out["density_error_max"] = d.max_density_error;
            return out;
          },
          "flow numbers of the current state")
      .def(
          "cell",
          [](const sph::Simulation& s) -> py::object {
            const auto c = s.cell_diagnostics();
            if (!c) return py::none();
            return metrics_dict(*c);
          },
          "the cell's metrics (DI, centroid, u_cell, area ...), or None without a cell")
      .def(
          "membrane_nodes",
          [](const sph::Simulation& s) -> py::object {
            if (s.cell() == nullptr) return py::none();
            return from_nodes(s.cell()->positions());
          },
          "the membrane nodes as an (n, 2) array (a copy), or None")
      .def(
          "check",
          [](const sph::Simulation& s) -> py::object {
            const auto f = s.check();
            if (!f) return py::none();
            return py::str(f->message());
          },
          "None while the state is physical, else what failed, where and when")
      .def("volume_flux", &sph::Simulation::volume_flux, py::arg("x"), py::arg("n") = 200,
           "volume flux through the section at x (m^2/s)");
  // The per-particle arrays, as views into the solver's storage.
  using Field = std::vector<double> sph::ParticleArrays::*;
  for (const auto& [name, field] : {std::pair<const char*, Field>{"x", &sph::ParticleArrays::x},
                                    {"y", &sph::ParticleArrays::y},
                                    {"vx", &sph::ParticleArrays::vx},
                                    {"vy", &sph::ParticleArrays::vy},
                                    {"density", &sph::ParticleArrays::rho},
                                    {"pressure", &sph::ParticleArrays::p}}) {
    sim.def_property_readonly(name, [field = field](py::object self) {
      return view(self.cast<const sph::Simulation&>().particles().*field, self);
    });
  }
}

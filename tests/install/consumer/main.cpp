// Uses an installed rbcflow as a library: reads a case, relaxes the membrane
// rest shape with the shared membrane library, and steps the SPH solver on the
// channel of a plasma-only case. Prints what it computed; exit 0 when sane.
#include <rbc/cases/cell.hpp>
#include <rbc/cases/reader.hpp>
#include <rbc/membrane/metrics.hpp>
#include <rbc/sph/simulation.hpp>
#include <rbc/version.hpp>

#include <cmath>
#include <cstdio>
#include <exception>

int main(int argc, char** argv) {
  if (argc != 3) {
    std::fprintf(stderr, "usage: rbcflow_consumer CELL_CASE.toml PLASMA_CASE.toml\n");
    return 2;
  }
  try {
    std::printf("built against %s\n", rbc::version_line().c_str());
    // The membrane: its relaxed rest shape.
    const rbc::cases::Scene cell_scene = rbc::cases::read_case(argv[1]);
    const rbc::membrane::RestShapeResult rest = rbc::cases::relaxed_cell(*cell_scene.membrane);
    const double di = rbc::membrane::deformation_index(rest.nodes);
    std::printf("rest shape: %s after %d iterations, %ld nodes, area %.4g um^2, DI %.4f\n",
                rest.converged ? "converged" : "NOT converged", rest.iterations, static_cast<long>(rest.nodes.cols()),
                rbc::membrane::area(rest.nodes) * 1e12, di);

    // The same channel without the cell: a few SPH steps of plasma.
    const rbc::cases::Scene plasma = rbc::cases::read_case(argv[2], {"sph.spacing=0.4 um"});
    rbc::sph::Simulation sim(plasma);
    for (int k = 0; k < 20; ++k) sim.step();
    const auto d = sim.diagnostics();
    std::printf("SPH: %d moving particles, %ld steps to t = %.4g us, u_max %.4g m/s\n", sim.moving_count(), sim.steps(),
                sim.time() * 1e6, d.u_max);
    const bool sane = rest.converged && di > 0.2 && di < 0.6 && sim.steps() == 20 && sim.time() > 0.0 &&
                      std::isfinite(d.u_max) && d.u_max > 0.0 && !sim.check().has_value();
    std::printf("%s\n", sane ? "consumer: OK" : "consumer: FAILED");
    return sane ? 0 : 1;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "consumer: error: %s\n", e.what());
    return 1;
  }
}

#include <rbc/cases/cell.hpp>
#include <rbc/cases/periodic.hpp>
#include <rbc/cases/phase.hpp>
#include <rbc/cases/reader.hpp>
#include <rbc/ib/estimate.hpp>
#include <rbc/ib/mesh.hpp>
#include <rbc/ib/solver.hpp>
#include <rbc/io/atomic_file.hpp>
#include <rbc/io/hdf5_fields.hpp>
#include <rbc/membrane/contact.hpp>
#include <rbc/membrane/jacobian.hpp>
#include <rbc/membrane/metrics.hpp>

#include <Eigen/LU>

#include <deal.II/base/function.h>
#include <deal.II/base/index_set.h>
#include <deal.II/base/mpi.h>
#include <deal.II/base/quadrature_lib.h>
#include <deal.II/distributed/solution_transfer.h>
#include <deal.II/dofs/dof_handler.h>
#include <deal.II/dofs/dof_tools.h>
#include <deal.II/fe/fe_q.h>
#include <deal.II/fe/fe_system.h>
#include <deal.II/fe/fe_values.h>
#include <deal.II/fe/mapping_q.h>
#include <deal.II/grid/grid_tools.h>
#include <deal.II/lac/affine_constraints.h>
#include <deal.II/lac/dynamic_sparsity_pattern.h>
#include <deal.II/lac/full_matrix.h>
#include <deal.II/lac/petsc_sparse_matrix.h>
#include <deal.II/lac/petsc_vector.h>
#include <deal.II/lac/sparsity_tools.h>
#include <deal.II/numerics/data_out.h>
#include <deal.II/numerics/vector_tools.h>

#include <petscksp.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <stdexcept>
#include <tuple>

namespace rbc::ib {

namespace {

using namespace dealii;
using Clock = std::chrono::steady_clock;
using dof_t = types::global_dof_index;

void petsc_check(PetscErrorCode ierr, const char* what) {
  if (ierr != 0)
    throw std::runtime_error(std::string("PETSc error in ") + what + " (code " + std::to_string(ierr) + ")");
}

// One membrane node's place in the velocity field: u(X_k)_c = Σ value · u[dof],
// with constraints resolved, so that only free unknowns appear.
struct Stencil {
  std::vector<std::pair<dof_t, double>> comp[2];
};

// The one walk over the interpolation J (the stencils of all nodes) that
// J u, Jᵀ F, Jᵀ g and the rows of Jᵀ H J all take: visit(k, c, i, a) for
// every locally owned unknown i in component c of node k's stencil, weight a.
template <class Visit>
void for_each_owned(const std::vector<Stencil>& st, const IndexSet& owned, Visit&& visit) {
  for (std::size_t k = 0; k < st.size(); ++k) {
    for (int c = 0; c < 2; ++c) {
      for (const auto& [i, a] : st[k].comp[c]) {
        if (owned.is_element(i)) visit(static_cast<Eigen::Index>(k), c, i, a);
      }
    }
  }
}

// A rank's rows of a sparse matrix, CSR with global column indices sorted
// within each row (PETSc's own order), first row `first_row`.
struct SystemRows {
  PetscInt first_row = 0;
  std::vector<PetscInt> start{0}, cols;
  std::vector<PetscScalar> vals;
  void clear() {
    start.assign(1, 0);
    cols.clear();
    vals.clear();
  }
  [[nodiscard]] PetscInt size() const { return static_cast<PetscInt>(start.size()) - 1; }
};

// Quadrature data of one locally owned cell, kept so that the per-step loops
// need no mapping evaluations.
struct CellCache {
  std::vector<dof_t> dofs;
  std::vector<double> jxw;         // [q]
  std::vector<Tensor<1, 2>> grad;  // [q * n_scalar + a], velocity base shape gradients
};

}  // namespace

struct Solver::Impl {
  Impl(const cases::Scene& s, MPI_Comm c);
  ~Impl() {
    if (ksp != nullptr) KSPDestroy(&ksp);
    if (system != nullptr) MatDestroy(&system);
  }

  // ---- set-up
  void setup_dofs();
  void build_cell_cache();
  void assemble_constant();
  void build_locator();
  void mark_for_membrane();
  void adapt_to_membrane();  // re-fits the refined band, moving the solution across
  void update_numbers();
  void rebuild_for_mesh();  // caches, constant matrices, locator and numbers after the mesh changed
  // The locally owned unknowns of components 0 .. n_components-1, with their component.
  [[nodiscard]] std::vector<std::pair<dof_t, unsigned>> owned_components(unsigned n_components) const;

  // ---- per step
  [[nodiscard]] std::optional<std::pair<typename DoFHandler<2>::active_cell_iterator, Point<2>>> locate(
      const Point<2>& p) const;
  bool locate_nodes(std::vector<Stencil>& st) const;  // collective; false when a node is in no cell
  std::vector<Eigen::MatrixXd> force_jacobians(const membrane::Nodes& x) const;  // one per cell
  [[nodiscard]] double area_kappa(std::size_t c) const;
  void assemble_rank_one(const std::vector<Stencil>& st, const membrane::Nodes& x);
  void assemble_matrix(const std::vector<Stencil>* st, const std::vector<Eigen::MatrixXd>* h);
  void append_step_row(PetscInt r);  // assemble_matrix: one row of the constant part plus the coupling
  // Several cells: cell c's nodes are columns first[c] .. first[c + 1] − 1 of x.
  [[nodiscard]] std::size_t cell_of_node(Eigen::Index k) const;
  [[nodiscard]] membrane::Nodes block(const membrane::Nodes& all, std::size_t c) const {
    return all.middleCols(first[c], first[c + 1] - first[c]);
  }
  void refresh_blocks();
  void factorise();
  void assemble_rhs(const std::vector<Stencil>* st, const membrane::Nodes* f);
  void solve();
  membrane::Nodes interpolate(const std::vector<Stencil>& st) const;  // collective
  std::optional<Failure> step();
  [[nodiscard]] std::optional<std::string> in_the_wall(const membrane::Nodes& nodes, const char* verb) const;

  MPI_Comm comm;
  int rank = 0, ranks = 1;
  cases::Scene scene;
  std::string case_text;  // case.used.toml's parameters: a root attribute of every field file
  cases::ChannelGeometry channel;
  bool periodic = true;
  double rho, mu, dt;
  bool convection = false;
  double coupling = 1.0;  // 1 semi-implicit, 0 explicit

  parallel::distributed::Triangulation<2> tria;
  FESystem<2> fe;
  MappingQ<2> mapping;
  DoFHandler<2> dof;
  QGauss<2> quad;
  IndexSet owned, relevant;
  AffineConstraints<double> constraints;
  DynamicSparsityPattern base_dsp;
  std::vector<CellCache> cache;
  std::vector<std::pair<unsigned, unsigned>> vel_dofs;  // (component, base index) per cell dof; comp 2 = pressure
  std::vector<double> base_phi;                         // [q * n_scalar + a]
  unsigned n_scalar = 0;
  // The constant part of the system matrix (ρ/Δt M + μ K and the pressure
  // blocks, constraints condensed): its owned rows, assembled once per mesh.
  SystemRows base_rows;
  SystemRows step_rows;                                              // this step's: the constant part + the coupling
  std::vector<std::vector<std::pair<dof_t, double>>> coupling_rows;  // [owned row]: −c Δt Jᵀ H J, in order
  Mat system = nullptr;                                              // the matrix the factorisation is of
  std::vector<double> scratch;                                       // assemble_matrix: one row's values by column
  std::vector<char> in_row;                                          // assemble_matrix: columns in that row
  std::vector<PetscInt> new_cols;

  PETScWrappers::MPI::SparseMatrix mass;
  PETScWrappers::MPI::Vector rhs, forcing, solution;
  PETScWrappers::MPI::Vector w_area, z_area;  // the area term's rank-one update: A' = A + σ w wᵀ
  double sigma = 0.0;
  bool rank_one = false;
  // Several cells: one rank-one term per cell, A' = A + Σ σ_c w_c w_cᵀ (Woodbury).
  std::vector<PETScWrappers::MPI::Vector> w_cells, z_cells;
  std::vector<double> sigma_cells;
  PETScWrappers::MPI::Vector ghosted;  // uⁿ with the ghost values this rank reads
  KSP ksp = nullptr;
  bool matrix_fixed = false;  // the factorisation can be reused
  double factor_s = 0.0;
  long n_factor = 0;

  // membranes: one per cell, their nodes side by side in x and v
  std::vector<membrane::Membrane> mems;
  std::vector<Eigen::Index> first{0};   // first column of each cell in x, and the total
  std::vector<membrane::Nodes> blocks;  // several cells: each cell's nodes (refresh_blocks)
  membrane::ContactLaw contact;
  membrane::ContactLaw wall_contact;  // the same law with the walls' strength (ib.wall_contact_strength)
  membrane::Nodes x, v;
  membrane::Nodes x_at_adapt;              // node positions when the band was last fitted
  std::vector<membrane::Nodes> band_fits;  // x at every re-fit, for a restore to replay
  int adaptations = 0;
  // cell locator: locally owned cells in x-buckets
  std::vector<std::vector<typename DoFHandler<2>::active_cell_iterator>> buckets;
  double bucket_width = 1.0;

  double t = 0.0;
  long n_steps = 0;
  IbNumbers num;
};

Solver::Impl::Impl(const cases::Scene& s, MPI_Comm c)
    : comm(c),
      scene(s),
      case_text(cases::to_case_toml(s)),
      channel(s.channel),
      rho(s.fluid.density),
      mu(s.fluid.viscosity),
      dt(s.ib.time_step),
      tria(c, Triangulation<2>::limit_level_difference_at_vertices),
      fe(FE_Q<2>(static_cast<unsigned>(s.ib.degree)), 2, FE_Q<2>(static_cast<unsigned>(s.ib.degree - 1)), 1),
      mapping(static_cast<unsigned>(s.ib.degree)),
      quad(static_cast<unsigned>(s.ib.degree + 1)) {
  rank = static_cast<int>(Utilities::MPI::this_mpi_process(comm));
  ranks = static_cast<int>(Utilities::MPI::n_mpi_processes(comm));
  periodic = s.ib.driving == cases::IbDriving::periodic_body_force;
  convection = s.ib.convection;
  coupling = s.ib.coupling == cases::IbCoupling::semi_implicit ? 1.0 : 0.0;
  refuse_unsupported(s);
  cases::Phase phase("building the IB mesh and its system");
  make_channel_mesh(tria, channel, s.ib.cells_across, s.ib.refinement, periodic);
  phase.tick(std::to_string(tria.n_global_active_cells()) + " cells after the global refinements");
  contact = {s.contact.range, s.contact.strength};
  wall_contact = {s.contact.range, s.ib.wall_strength(s.contact)};
  if (s.membrane) {
    // The clearance from the mesh's formula, which `rbcflow check` applies
    // too (test IbEstimate.WallClearanceIsHalfTheBuiltMeshsSmallestCell).
    const std::vector<cases::PlacedCell> placed = cases::place_cells(s, channel, wall_clearance(s));
    for (const cases::PlacedCell& pc : placed) {
      mems.emplace_back(cases::membrane_parameters(pc.spec));
      first.push_back(first.back() + pc.nodes.cols());
    }
    x.resize(2, first.back());
    for (std::size_t k = 0; k < placed.size(); ++k) x.middleCols(first[k], placed[k].nodes.cols()) = placed[k].nodes;
    v = membrane::Nodes::Zero(2, x.cols());
    refresh_blocks();
    for (int l = 0; l < s.ib.membrane_refinement; ++l) {
      mark_for_membrane();
      tria.execute_coarsening_and_refinement();
      phase.tick(std::to_string(tria.n_global_active_cells()) + " cells after band level " + std::to_string(l + 1));
    }
    x_at_adapt = x;
  }
  setup_dofs();
  phase.tick(std::to_string(dof.n_dofs()) + " unknowns distributed; assembling and factorising");
  rebuild_for_mesh();
}

void Solver::Impl::update_numbers() {
  num.cells = tria.n_global_active_cells();
  num.dofs = dof.n_dofs();
  num.h_min = GridTools::minimal_cell_diameter(tria, mapping);
  num.dt = dt;
  num.degree = scene.ib.degree;
  num.ranks = ranks;
  if (scene.membrane) num.dt_explicit = mu * num.h_min / (scene.membrane->kl / scene.membrane->l0);
}

// Refinement flags: cells within the band of the membrane (nearest node,
// periodic in x) want refinement + membrane_refinement levels, the others the
// base level.
void Solver::Impl::mark_for_membrane() {
  const int base = scene.ib.refinement, target = base + scene.ib.membrane_refinement;
  const double band = scene.ib.membrane_band, length = channel.length();
  for (const auto& cell : tria.active_cell_iterators()) {
    if (!cell->is_locally_owned()) continue;
    const Point<2> c = cell->center();
    double d2 = std::numeric_limits<double>::infinity();
    for (Eigen::Index k = 0; k < x.cols(); ++k) {
      const double dx = cases::nearest_image(c[0] - x(0, k), 0.0, length);
      const double dy = c[1] - x(1, k);
      d2 = std::min(d2, dx * dx + dy * dy);
    }
    const double reach = band + 0.5 * cell->diameter();
    const int want = d2 < reach * reach ? target : base;
    if (cell->level() < want)
      cell->set_refine_flag();
    else if (cell->level() > want)
      cell->set_coarsen_flag();
  }
}

void Solver::Impl::adapt_to_membrane() {
  band_fits.push_back(x);
  mark_for_membrane();
  parallel::distributed::SolutionTransfer<2, PETScWrappers::MPI::Vector> transfer(dof);
  tria.prepare_coarsening_and_refinement();
  transfer.prepare_for_coarsening_and_refinement(ghosted);
  tria.execute_coarsening_and_refinement();
  setup_dofs();
  PETScWrappers::MPI::Vector moved(owned, comm);
  transfer.interpolate(moved);
  constraints.distribute(moved);
  solution = moved;
  ghosted = moved;
  ghosted.update_ghost_values();
  rebuild_for_mesh();
  x_at_adapt = x;
  ++adaptations;
}

void Solver::Impl::rebuild_for_mesh() {
  build_cell_cache();
  assemble_constant();
  build_locator();
  update_numbers();
  matrix_fixed = false;
  if (ksp != nullptr) KSPDestroy(&ksp);  // the matrix sizes changed: a new solver
  ksp = nullptr;
}

std::vector<std::pair<dof_t, unsigned>> Solver::Impl::owned_components(unsigned n_components) const {
  std::vector<std::pair<dof_t, unsigned>> out;
  for (unsigned c = 0; c < n_components; ++c) {
    const IndexSet of_c = DoFTools::extract_dofs(dof, fe.component_mask(FEValuesExtractors::Scalar(c)));
    for (const dof_t i : of_c) {
      if (owned.is_element(i)) out.emplace_back(i, c);
    }
  }
  return out;
}

void Solver::Impl::setup_dofs() {
  if (dof.n_dofs() == 0) dof.reinit(tria);  // once: a refit keeps the handler the transfer knows
  dof.distribute_dofs(fe);
  owned = dof.locally_owned_dofs();
  DoFTools::extract_locally_relevant_dofs(dof, relevant);

  const FEValuesExtractors::Vector velocities(0);
  constraints.clear();
  constraints.reinit(relevant);
  DoFTools::make_hanging_node_constraints(dof, constraints);
  if (periodic) {
    std::vector<GridTools::PeriodicFacePair<typename DoFHandler<2>::cell_iterator>> faces;
    GridTools::collect_periodic_faces(dof, inlet, outlet, 0, faces);
    DoFTools::make_periodicity_constraints<2, 2>(faces, constraints);
  }
  for (const types::boundary_id b : {bottom_wall, top_wall}) {
    VectorTools::interpolate_boundary_values(mapping, dof, b, Functions::ZeroFunction<2>(3), constraints,
                                             fe.component_mask(velocities));
  }
  if (periodic) {
    // Pressure is defined up to a constant: pin the first free pressure unknown.
    const IndexSet p_dofs = DoFTools::extract_dofs(dof, fe.component_mask(FEValuesExtractors::Scalar(2)));
    dof_t mine = dof.n_dofs();
    for (const dof_t i : p_dofs) {
      if (!constraints.is_constrained(i)) {
        mine = i;
        break;
      }
    }
    const dof_t pin = Utilities::MPI::min(mine, comm);
    if (relevant.is_element(pin)) constraints.add_line(pin);
  }
  constraints.close();
  constraints.make_consistent_in_parallel(owned, relevant, comm);

  base_dsp.reinit(dof.n_dofs(), dof.n_dofs(), relevant);
  DoFTools::make_sparsity_pattern(dof, base_dsp, constraints, false);
  SparsityTools::distribute_sparsity_pattern(base_dsp, owned, comm, relevant);

  rhs.reinit(owned, comm);
  w_area.reinit(owned, comm);
  z_area.reinit(owned, comm);
  forcing.reinit(owned, comm);
  solution.reinit(owned, comm);
  ghosted.reinit(owned, relevant, comm);

  vel_dofs.resize(fe.n_dofs_per_cell());
  for (unsigned i = 0; i < fe.n_dofs_per_cell(); ++i) {
    const auto ci = fe.system_to_component_index(i);
    vel_dofs[i] = {ci.first, ci.second};
  }
  n_scalar = fe.base_element(0).n_dofs_per_cell();
}

void Solver::Impl::build_cell_cache() {
  FEValues<2> fv(mapping, fe, quad, update_JxW_values | update_gradients | update_values);
  const FiniteElement<2>& base = fe.base_element(0);
  const unsigned nq = quad.size();
  base_phi.resize(nq * n_scalar);
  for (unsigned q = 0; q < nq; ++q) {
    for (unsigned a = 0; a < n_scalar; ++a) base_phi[q * n_scalar + a] = base.shape_value(a, quad.point(q));
  }
  // The gradient of a velocity base function: component c, base index a is
  // the FESystem shape function whose system_to_component_index is (c, a).
  std::vector<unsigned> sys_of_base(n_scalar);
  for (unsigned i = 0; i < fe.n_dofs_per_cell(); ++i) {
    if (vel_dofs[i].first == 0) sys_of_base[vel_dofs[i].second] = i;
  }
  cache.clear();
  for (const auto& cell : dof.active_cell_iterators()) {
    if (!cell->is_locally_owned()) continue;
    fv.reinit(cell);
    CellCache cc;
    cc.dofs.resize(fe.n_dofs_per_cell());
    cell->get_dof_indices(cc.dofs);
    cc.jxw.resize(nq);
    cc.grad.resize(nq * n_scalar);
    for (unsigned q = 0; q < nq; ++q) {
      cc.jxw[q] = fv.JxW(q);
      for (unsigned a = 0; a < n_scalar; ++a) cc.grad[q * n_scalar + a] = fv.shape_grad_component(sys_of_base[a], q, 0);
    }
    cache.push_back(std::move(cc));
  }
}

// The Stokes cell matrices (constant), the mass matrix for the right-hand side
// and the forcing (body force, or the inlet pressure as a traction).
void Solver::Impl::assemble_constant() {
  const FEValuesExtractors::Vector vel(0);
  const FEValuesExtractors::Scalar pre(2);
  FEValues<2> fv(mapping, fe, quad, update_values | update_gradients | update_JxW_values);
  const QGauss<1> face_quad(static_cast<unsigned>(scene.ib.degree + 1));
  FEFaceValues<2> ffv(mapping, fe, face_quad, update_values | update_JxW_values);
  const unsigned n = fe.n_dofs_per_cell();
  FullMatrix<double> cm(n, n), mm(n, n);
  Vector<double> cf(n);
  std::vector<dof_t> dofs(n);
  mass.reinit(owned, owned, base_dsp, comm);
  PETScWrappers::MPI::SparseMatrix constant;
  constant.reinit(owned, owned, base_dsp, comm);
  forcing = 0.0;
  const double g = scene.driving.pressure_gradient;
  const double body = periodic ? g : 0.0;                     // G as a force per volume along +x
  const double p_in = periodic ? 0.0 : g * channel.length();  // P_I = G L at the inlet, 0 at the outlet
  for (const auto& cell : dof.active_cell_iterators()) {
    if (!cell->is_locally_owned()) continue;
    fv.reinit(cell);
    cm = 0;
    mm = 0;
    cf = 0;
    for (unsigned q = 0; q < quad.size(); ++q) {
      const double w = fv.JxW(q);
      for (unsigned i = 0; i < n; ++i) {
        const Tensor<1, 2> phi_i = fv[vel].value(i, q);
        const Tensor<2, 2> gphi_i = fv[vel].gradient(i, q);
        const double div_i = fv[vel].divergence(i, q);
        const double psi_i = fv[pre].value(i, q);
        for (unsigned j = 0; j < n; ++j) {
          const Tensor<1, 2> phi_j = fv[vel].value(j, q);
          const double m = rho / dt * (phi_i * phi_j);
          cm(i, j) += w * (m + mu * scalar_product(gphi_i, fv[vel].gradient(j, q)) - div_i * fv[pre].value(j, q) -
                           psi_i * fv[vel].divergence(j, q));
          mm(i, j) += w * m;
        }
        cf(i) += w * body * phi_i[0];
      }
    }
    if (p_in != 0.0) {
      for (const unsigned f : cell->face_indices()) {
        if (!cell->face(f)->at_boundary() || cell->face(f)->boundary_id() != inlet) continue;
        ffv.reinit(cell, f);
        for (unsigned q = 0; q < face_quad.size(); ++q) {
          for (unsigned i = 0; i < n; ++i) cf(i) += ffv.JxW(q) * p_in * ffv[vel].value(i, q)[0];
        }
      }
    }
    cell->get_dof_indices(dofs);
    constraints.distribute_local_to_global(mm, dofs, mass);
    constraints.distribute_local_to_global(cf, dofs, forcing);
    constraints.distribute_local_to_global(cm, dofs, constant);
  }
  mass.compress(VectorOperation::add);
  forcing.compress(VectorOperation::add);
  constant.compress(VectorOperation::add);
  // Kept as rows, entries and values exactly as PETSc stores them, for each
  // step's matrix to start from (assemble_matrix).
  PetscInt lo = 0, hi = 0;
  petsc_check(MatGetOwnershipRange(constant.petsc_matrix(), &lo, &hi), "MatGetOwnershipRange");
  base_rows.clear();
  base_rows.first_row = lo;
  for (PetscInt r = lo; r < hi; ++r) {
    PetscInt n_cols = 0;
    const PetscInt* cols = nullptr;
    const PetscScalar* vals = nullptr;
    petsc_check(MatGetRow(constant.petsc_matrix(), r, &n_cols, &cols, &vals), "MatGetRow");
    base_rows.cols.insert(base_rows.cols.end(), cols, cols + n_cols);
    base_rows.vals.insert(base_rows.vals.end(), vals, vals + n_cols);
    base_rows.start.push_back(static_cast<PetscInt>(base_rows.cols.size()));
    petsc_check(MatRestoreRow(constant.petsc_matrix(), r, &n_cols, &cols, &vals), "MatRestoreRow");
  }
  coupling_rows.assign(static_cast<std::size_t>(hi - lo), {});
}

void Solver::Impl::build_locator() {
  const double length = channel.length();
  double wmax = 0.0;
  for (const auto& cell : dof.active_cell_iterators()) {
    if (!cell->is_locally_owned()) continue;
    const auto bb = cell->bounding_box();
    wmax = std::max(wmax, bb.get_boundary_points().second[0] - bb.get_boundary_points().first[0]);
  }
  wmax = Utilities::MPI::max(wmax, comm);
  bucket_width = std::max(wmax, 1e-3 * length);
  const auto nb = static_cast<std::size_t>(std::ceil(length / bucket_width)) + 1;
  buckets.assign(nb, {});
  for (const auto& cell : dof.active_cell_iterators()) {
    if (!cell->is_locally_owned()) continue;
    const auto bb = cell->bounding_box().get_boundary_points();
    const auto b0 = static_cast<std::size_t>(std::max(0.0, std::floor(bb.first[0] / bucket_width)));
    const auto b1 = std::min(nb - 1, static_cast<std::size_t>(std::floor(bb.second[0] / bucket_width)));
    for (std::size_t b = b0; b <= b1; ++b) buckets[b].push_back(cell);
  }
}

std::optional<std::pair<typename DoFHandler<2>::active_cell_iterator, Point<2>>> Solver::Impl::locate(
    const Point<2>& p) const {
  const auto b = static_cast<std::size_t>(
      std::clamp(std::floor(p[0] / bucket_width), 0.0, static_cast<double>(buckets.size() - 1)));
  for (const auto& cell : buckets[b]) {
    const auto bb = cell->bounding_box().get_boundary_points();
    const double margin = 0.05 * (bb.second[1] - bb.first[1]);
    if (p[0] < bb.first[0] - margin || p[0] > bb.second[0] + margin || p[1] < bb.first[1] - margin ||
        p[1] > bb.second[1] + margin) {
      continue;
    }
    try {
      const Point<2> u = mapping.transform_real_to_unit_cell(cell, p);
      if (GeometryInfo<2>::is_inside_unit_cell(u, 1e-12)) return std::make_pair(cell, u);
    } catch (const typename Mapping<2>::ExcTransformationFailed&) {
    }
  }
  return std::nullopt;
}

bool Solver::Impl::locate_nodes(std::vector<Stencil>& st) const {
  const int n = static_cast<int>(x.cols());
  st.assign(static_cast<std::size_t>(n), {});
  // This rank's stencils, flattened: node, then per component the count and (dof, value) pairs.
  std::vector<double> mine;
  std::vector<dof_t> dofs(fe.n_dofs_per_cell());
  for (int k = 0; k < n; ++k) {
    const Point<2> p(channel.wrap_x(x(0, k)), x(1, k));
    const auto found = locate(p);
    if (!found) continue;
    found->first->get_dof_indices(dofs);
    Stencil s;
    for (unsigned i = 0; i < fe.n_dofs_per_cell(); ++i) {
      const unsigned c = vel_dofs[i].first;
      if (c > 1) continue;
      const double val = fe.shape_value(i, found->second);
      if (val == 0.0) continue;
      if (constraints.is_constrained(dofs[i])) {
        const auto* entries = constraints.get_constraint_entries(dofs[i]);
        if (entries != nullptr) {
          for (const auto& [master, w] : *entries) s.comp[c].emplace_back(master, val * w);
        }
      } else {
        s.comp[c].emplace_back(dofs[i], val);
      }
    }
    mine.push_back(k);
    for (int c = 0; c < 2; ++c) {
      mine.push_back(static_cast<double>(s.comp[c].size()));
      for (const auto& [d, w] : s.comp[c]) {
        mine.push_back(static_cast<double>(d));
        mine.push_back(w);
      }
    }
  }
  const std::vector<std::vector<double>> all = Utilities::MPI::all_gather(comm, mine);
  std::vector<bool> have(static_cast<std::size_t>(n), false);
  for (const auto& buf : all) {  // rank order: the lowest rank that found a node keeps it
    std::size_t pos = 0;
    while (pos < buf.size()) {
      const auto k = static_cast<std::size_t>(buf[pos++]);
      Stencil s;
      for (int c = 0; c < 2; ++c) {
        const auto m = static_cast<std::size_t>(buf[pos++]);
        for (std::size_t e = 0; e < m; ++e, pos += 2)
          s.comp[c].emplace_back(static_cast<dof_t>(buf[pos]), buf[pos + 1]);
      }
      if (!have[k]) {
        st[k] = std::move(s);
        have[k] = true;
      }
    }
  }
  return std::all_of(have.begin(), have.end(), [](bool b) { return b; });
}

// H = ∂F/∂X of the membrane forces, exact (shared_membrane's force_jacobian),
// split as H = H_band − κ g gᵀ: the area term's rank-one part (κ = K_s/s_e²,
// g = ∇s) couples every node to every other and is applied by the
// Sherman–Morrison formula; the rest reaches two springs (bending) and goes
// into the sparse matrix.
std::vector<Eigen::MatrixXd> Solver::Impl::force_jacobians(const membrane::Nodes& x0) const {
  std::vector<Eigen::MatrixXd> h;
  if (mems.size() == 1) {
    h.emplace_back(membrane::force_jacobian(mems[0], x0).band);
    return h;
  }
  for (std::size_t c = 0; c < mems.size(); ++c) h.emplace_back(membrane::force_jacobian(mems[c], block(x0, c)).band);
  return h;
}

double Solver::Impl::area_kappa(std::size_t c) const {
  const auto& p = mems[c].parameters();
  return p.ks / (p.area_target * p.area_target);
}

std::size_t Solver::Impl::cell_of_node(Eigen::Index k) const {
  std::size_t c = 0;
  while (first[c + 1] <= k) ++c;
  return c;
}

void Solver::Impl::refresh_blocks() {
  if (mems.size() < 2) return;
  blocks.resize(mems.size());
  for (std::size_t c = 0; c < mems.size(); ++c) blocks[c] = block(x, c);
}

void Solver::Impl::assemble_matrix(const std::vector<Stencil>* st, const std::vector<Eigen::MatrixXd>* h) {
  // The constant rows, plus the coupling −c Δt Jᵀ H J in the owned rows its
  // stencils reach (H reaches two springs: bending). Each coupling value is
  // added to its entry in the order the stencils give it, as PETSc's
  // MatSetValues(ADD_VALUES) would add it; the rows are then handed to PETSc
  // whole, instead of a sparsity pattern rebuilt and every cell matrix
  // distributed again each step.
  const PetscInt lo = base_rows.first_row;
  bool coupled = false;
  if (st != nullptr && h != nullptr) {
    for_each_owned(*st, owned, [&](Eigen::Index k, int c, dof_t i, double a) {
      auto& row = coupling_rows[static_cast<std::size_t>(static_cast<PetscInt>(i) - lo)];
      // Node k is node kk of its cell's ring of n (one cell: the whole x).
      const std::size_t cell = cell_of_node(k);
      const Eigen::Index base = first[cell], n = first[cell + 1] - base, kk = k - base;
      const Eigen::MatrixXd& hc = (*h)[cell];
      for (Eigen::Index o = -2; o <= 2; ++o) {
        const Eigen::Index ll = ((kk + o) % n + n) % n;
        const Eigen::Index l = base + ll;
        for (int d = 0; d < 2; ++d) {
          const double hkl = hc(2 * kk + c, 2 * ll + d);
          if (hkl == 0.0) continue;
          for (const auto& [j, b] : (*st)[static_cast<std::size_t>(l)].comp[d]) {
            row.emplace_back(j, -coupling * dt * a * hkl * b);
            coupled = true;
          }
        }
      }
    });
  }
  const SystemRows* rows = &base_rows;
  if (coupled) {
    step_rows.clear();
    step_rows.first_row = lo;
    scratch.resize(dof.n_dofs());
    in_row.resize(dof.n_dofs(), 0);
    for (PetscInt r = 0; r < base_rows.size(); ++r) append_step_row(r);
    rows = &step_rows;
  }
  if (system != nullptr) MatDestroy(&system);
  const PetscInt m = rows->size();
  petsc_check(MatCreateMPIAIJWithArrays(comm, m, m, PETSC_DETERMINE, PETSC_DETERMINE, rows->start.data(),
                                        rows->cols.data(), rows->vals.data(), &system),
              "MatCreateMPIAIJWithArrays");
  matrix_fixed = false;
}

// Row r of this step's matrix: the constant row, each entry starting from its
// constant value (0 if new) and taking the coupling values in the order they
// came; columns sorted, as PETSc keeps them.
void Solver::Impl::append_step_row(PetscInt r) {
  const auto ri = static_cast<std::size_t>(r);
  const auto b0 = static_cast<std::ptrdiff_t>(base_rows.start[ri]);
  const auto b1 = static_cast<std::ptrdiff_t>(base_rows.start[ri + 1]);
  const std::size_t from = step_rows.cols.size();
  step_rows.cols.insert(step_rows.cols.end(), base_rows.cols.begin() + b0, base_rows.cols.begin() + b1);
  auto& extra = coupling_rows[ri];
  if (extra.empty()) {
    step_rows.vals.insert(step_rows.vals.end(), base_rows.vals.begin() + b0, base_rows.vals.begin() + b1);
  } else {
    for (std::ptrdiff_t b = b0; b < b1; ++b) {
      const auto col = static_cast<std::size_t>(base_rows.cols[static_cast<std::size_t>(b)]);
      scratch[col] = base_rows.vals[static_cast<std::size_t>(b)];
      in_row[col] = 1;
    }
    new_cols.clear();
    for (const auto& [j, value] : extra) {
      if (in_row[j] == 0) {
        in_row[j] = 1;
        scratch[j] = 0.0;
        new_cols.push_back(static_cast<PetscInt>(j));
      }
      scratch[j] += value;
    }
    extra.clear();
    std::sort(new_cols.begin(), new_cols.end());
    step_rows.cols.insert(step_rows.cols.end(), new_cols.begin(), new_cols.end());
    const auto mid = step_rows.cols.begin() + static_cast<std::ptrdiff_t>(from) + (b1 - b0);
    std::inplace_merge(step_rows.cols.begin() + static_cast<std::ptrdiff_t>(from), mid, step_rows.cols.end());
    for (std::size_t e = from; e < step_rows.cols.size(); ++e) {
      const auto col = static_cast<std::size_t>(step_rows.cols[e]);
      step_rows.vals.push_back(scratch[col]);
      in_row[col] = 0;
    }
  }
  step_rows.start.push_back(static_cast<PetscInt>(step_rows.cols.size()));
}

void Solver::Impl::factorise() {
  const auto t0 = Clock::now();
  if (ksp == nullptr) {
    petsc_check(KSPCreate(comm, &ksp), "KSPCreate");
    petsc_check(KSPSetType(ksp, KSPPREONLY), "KSPSetType");
    PC pc;
    petsc_check(KSPGetPC(ksp, &pc), "KSPGetPC");
    // LU. (The system is symmetric, but MUMPS LDLᵀ measured no faster here:
    // 24.9 s against 22.0 s of factorisation over study A.)
    petsc_check(PCSetType(pc, PCLU), "PCSetType");
    petsc_check(PCFactorSetMatSolverType(pc, MATSOLVERMUMPS), "PCFactorSetMatSolverType");
    // MUMPS's ordering: approximate minimum degree (ICNTL(7) = 0) instead of
    // its automatic choice (METIS here). The system's pattern changes every
    // step with a cell, so every factorisation is analysed again, and AMD's
    // analysis is the cheaper: 8 cells, 50 steps, 3.43-3.49 s of
    // factorisation against 5.6-6.4 s (docs/BENCHMARKS.md §15b); MUMPS reads
    // the option at each analysis. A PETSC_OPTIONS entry of the user's wins.
    PetscBool set = PETSC_FALSE;
    petsc_check(PetscOptionsHasName(nullptr, nullptr, "-mat_mumps_icntl_7", &set), "PetscOptionsHasName");
    if (set == PETSC_FALSE)
      petsc_check(PetscOptionsSetValue(nullptr, "-mat_mumps_icntl_7", "0"), "PetscOptionsSetValue");
  }
  petsc_check(KSPSetOperators(ksp, system, system), "KSPSetOperators");
  petsc_check(KSPSetUp(ksp), "KSPSetUp (MUMPS factorisation)");
  matrix_fixed = true;
  factor_s += std::chrono::duration<double>(Clock::now() - t0).count();
  ++n_factor;
}

void Solver::Impl::assemble_rhs(const std::vector<Stencil>* st, const membrane::Nodes* f) {
  mass.vmult(rhs, solution);  // ρ/Δt M uⁿ (condensed)
  rhs += forcing;
  if (convection) {
    const unsigned nq = quad.size();
    const unsigned nd = fe.n_dofs_per_cell();
    Vector<double> cr(nd);
    std::vector<double> ul(nd);
    for (const auto& cc : cache) {
      for (unsigned i = 0; i < nd; ++i) ul[i] = ghosted[cc.dofs[i]];
      cr = 0;
      for (unsigned q = 0; q < nq; ++q) {
        double u[2] = {0, 0};
        Tensor<1, 2> gu[2];
        for (unsigned i = 0; i < nd; ++i) {
          const auto [c, a] = vel_dofs[i];
          if (c > 1) continue;
          u[c] += ul[i] * base_phi[q * n_scalar + a];
          gu[c] += ul[i] * cc.grad[q * n_scalar + a];
        }
        const double conv[2] = {u[0] * gu[0][0] + u[1] * gu[0][1], u[0] * gu[1][0] + u[1] * gu[1][1]};
        for (unsigned i = 0; i < nd; ++i) {
          const auto [c, a] = vel_dofs[i];
          if (c > 1) continue;
          cr(i) -= rho * conv[c] * base_phi[q * n_scalar + a] * cc.jxw[q];
        }
      }
      constraints.distribute_local_to_global(cr, cc.dofs, rhs);
    }
    rhs.compress(VectorOperation::add);
  }
  if (st != nullptr && f != nullptr) {
    // Jᵀ F: each node's force at the unknowns that carry its velocity.
    for_each_owned(*st, owned, [&](Eigen::Index k, int c, dof_t i, double a) { rhs(i) += a * (*f)(c, k); });
    rhs.compress(VectorOperation::add);
  }
}

void Solver::Impl::assemble_rank_one(const std::vector<Stencil>& st, const membrane::Nodes& x0) {
  if (mems.size() > 1) {
    // One term per cell: w_c = Jᵀ g_c over the cell's own nodes.
    w_cells.resize(mems.size());
    z_cells.resize(mems.size());
    sigma_cells.resize(mems.size());
    for (std::size_t c = 0; c < mems.size(); ++c) {
      const Eigen::VectorXd g = membrane::area_gradient(block(x0, c));
      w_cells[c].reinit(owned, comm);
      z_cells[c].reinit(owned, comm);
      for_each_owned(st, owned, [&](Eigen::Index k, int comp, dof_t i, double a) {
        if (k >= first[c] && k < first[c + 1]) w_cells[c](i) += a * g(2 * (k - first[c]) + comp);
      });
      w_cells[c].compress(VectorOperation::add);
      sigma_cells[c] = coupling * dt * area_kappa(c);
    }
    rank_one = coupling > 0.0;
    return;
  }
  // w = Jᵀ g, σ = Δt κ: −Δt Jᵀ(−κ g gᵀ)J = σ w wᵀ.
  const Eigen::VectorXd g = membrane::area_gradient(x0);
  w_area = 0.0;
  for_each_owned(st, owned, [&](Eigen::Index k, int c, dof_t i, double a) { w_area(i) += a * g(2 * k + c); });
  w_area.compress(VectorOperation::add);
  sigma = coupling * dt * area_kappa(0);
  rank_one = sigma > 0.0;
}

void Solver::Impl::solve() {
  if (!matrix_fixed) factorise();
  petsc_check(KSPSolve(ksp, rhs, solution), "KSPSolve");
  if (rank_one && mems.size() > 1) {
    // Woodbury: (A + W S Wᵀ)⁻¹ b = y − Z (S⁻¹ + Wᵀ Z)⁻¹ Wᵀ y, y = A⁻¹ b, Z = A⁻¹ W.
    const auto k = static_cast<Eigen::Index>(mems.size());
    Eigen::MatrixXd small(k, k);
    Eigen::VectorXd r(k);
    for (Eigen::Index a = 0; a < k; ++a) {
      petsc_check(KSPSolve(ksp, w_cells[a], z_cells[a]), "KSPSolve (rank-one update)");
    }
    for (Eigen::Index a = 0; a < k; ++a) {
      r(a) = w_cells[a] * solution;
      for (Eigen::Index b = 0; b < k; ++b) small(a, b) = w_cells[a] * z_cells[b];
      small(a, a) += 1.0 / sigma_cells[a];
    }
    const Eigen::VectorXd coef = small.partialPivLu().solve(r);
    for (Eigen::Index b = 0; b < k; ++b) solution.add(-coef(b), z_cells[b]);
  } else if (rank_one) {
    // Sherman–Morrison: (A + σ w wᵀ)⁻¹ b = y − z σ (wᵀy)/(1 + σ wᵀz), y = A⁻¹b, z = A⁻¹w.
    petsc_check(KSPSolve(ksp, w_area, z_area), "KSPSolve (rank-one update)");
    const double factor = sigma * (w_area * solution) / (1.0 + sigma * (w_area * z_area));
    solution.add(-factor, z_area);
  }
  constraints.distribute(solution);
}

membrane::Nodes Solver::Impl::interpolate(const std::vector<Stencil>& st) const {
  const auto n = static_cast<Eigen::Index>(st.size());
  membrane::Nodes u = membrane::Nodes::Zero(2, n);
  for_each_owned(st, owned, [&](Eigen::Index k, int c, dof_t i, double a) { u(c, k) += a * solution(i); });
  membrane::Nodes sum(2, n);
  Utilities::MPI::sum(ArrayView<const double>(u.data(), static_cast<std::size_t>(u.size())), comm,
                      ArrayView<double>(sum.data(), static_cast<std::size_t>(sum.size())));
  return sum;
}

// No membrane in the wall (MODEL.md 3). The mesh's boundary only
// approximates a curved wall, so a node can lie beyond the wall and still in
// a cell of the mesh: the exact wall decides (a plugged stiff cell with the
// refined band was pressed 17 pm into it, docs/STABILITY.md). The message for
// the first node beyond the wall, or nothing.
std::optional<std::string> Solver::Impl::in_the_wall(const membrane::Nodes& nodes, const char* verb) const {
  for (Eigen::Index k = 0; k < nodes.cols(); ++k) {
    const double d = channel.signed_distance(nodes.col(k));
    if (d < 0.0) {
      char buf[200];
      std::snprintf(buf, sizeof buf, "membrane node %ld %s %.3g um inside the wall, at (%.4g, %.4g) um",
                    static_cast<long>(k), verb, -d * 1e6, nodes(0, k) * 1e6, nodes(1, k) * 1e6);
      return std::string(buf);
    }
  }
  return std::nullopt;
}

std::optional<Failure> Solver::Impl::step() {
  auto fail = [&](const std::string& what) { return Failure{what, t, n_steps + 1, std::nullopt, {0.0, 0.0}}; };
  // A state set from outside (set_cell, restore) is checked too: every step checks the nodes it moves.
  if (!mems.empty()) {
    if (auto inside = in_the_wall(x, "is")) return fail(*inside);
  }
  // The refined band follows the cell: re-fitted once a node has moved half its width.
  if (!mems.empty() && scene.ib.membrane_refinement > 0 &&
      (x - x_at_adapt).colwise().norm().maxCoeff() > 0.5 * scene.ib.membrane_band) {
    adapt_to_membrane();
  }
  const PETScWrappers::MPI::Vector before = solution;
  std::vector<Stencil> st;
  membrane::Nodes f;
  if (!mems.empty()) {
    if (!locate_nodes(st)) {
      int worst = 0;
      double dmin = 1e300;
      for (Eigen::Index k = 0; k < x.cols(); ++k) {
        const double d = channel.signed_distance(x.col(k));
        if (d < dmin) {
          dmin = d;
          worst = static_cast<int>(k);
        }
      }
      return fail("membrane node " + std::to_string(worst) + " at (" + std::to_string(x(0, worst) * 1e6) + ", " +
                  std::to_string(x(1, worst) * 1e6) + ") um has left the fluid domain (wall distance " +
                  std::to_string(dmin * 1e6) + " um)");
    }
    f.resize(2, x.cols());
    const bool several = mems.size() > 1;
    for (std::size_t c = 0; c < mems.size(); ++c) {
      const std::string which = several ? " of cell " + std::to_string(c) : std::string();
      membrane::Nodes fc;
      const membrane::Nodes& xc = several ? blocks[c] : x;
      const membrane::ForceEvaluation ev = mems[c].forces(xc, several ? fc : f);
      if (several) f.middleCols(first[c], fc.cols()) = fc;
      if (ev.fold) {
        return fail("the membrane" + which + " folded at node " + std::to_string(ev.fold->node) + " (turning angle " +
                    std::to_string(ev.fold->angle) + " rad)");
      }
      if (const auto cross = membrane::self_intersection(xc)) {
        return fail("the membrane" + which + " intersects itself: segments at nodes " + std::to_string(cross->first) +
                    " and " + std::to_string(cross->second) + " cross");
      }
    }
    if (several) {
      // Two cells' membranes crossing: the contact failed to keep them apart.
      const double length = channel.length();
      for (std::size_t a = 0; a < blocks.size(); ++a) {
        for (std::size_t b = a + 1; b < blocks.size(); ++b) {
          if (const auto cross = membrane::periodic_ring_crossing(blocks[a], blocks[b], length)) {
            return fail("the membranes of cells " + std::to_string(a) + " and " + std::to_string(b) +
                        " cross (segments at node " + std::to_string(cross->first) + " of cell " + std::to_string(a) +
                        " and node " + std::to_string(cross->second) + " of cell " + std::to_string(b) + ")");
          }
        }
      }
      // The contact between cells, explicit (its stiffness, 2 strength/range, is ~1e-3 of the springs').
      std::vector<const membrane::Nodes*> xs;
      std::vector<membrane::Nodes> fcs;
      for (const membrane::Nodes& b : blocks) {
        xs.push_back(&b);
        fcs.push_back(membrane::Nodes::Zero(2, b.cols()));
      }
      std::vector<membrane::Nodes*> fs;
      for (membrane::Nodes& fc : fcs) fs.push_back(&fc);
      (void)membrane::add_contact_forces(xs, length, contact, fs);
      for (std::size_t c = 0; c < fcs.size(); ++c) f.middleCols(first[c], fcs[c].cols()) += fcs[c];
    }
    // The walls, as one more ring of the same contact law (ib.wall_contact):
    // the mesh does not resolve a plasma film thinner than its cells, and
    // without it a stiff cell's film closed (14 nm; 0.4 nm refined) and the
    // cell stuck to the wall where SPH's, held off by its wall repulsion,
    // passed (docs/STABILITY.md). Explicit, as between cells; its strength
    // may differ from the cells' (ib.wall_contact_strength).
    if (scene.ib.wall_contact) {
      (void)membrane::add_wall_contact_forces(
          x,
          [this](const Eigen::Vector2d& p) {
            const cases::ChannelGeometry::WallFoot w = channel.nearest_wall(p);
            return membrane::WallDistance{w.distance, w.normal};
          },
          wall_contact, f);
    }
    if (coupling > 0.0) {
      const std::vector<Eigen::MatrixXd> h = force_jacobians(x);
      assemble_matrix(&st, &h);
      assemble_rank_one(st, x);
    } else if (!matrix_fixed) {
      assemble_matrix(nullptr, nullptr);
    }
  } else if (!matrix_fixed) {
    assemble_matrix(nullptr, nullptr);
  }
  assemble_rhs(mems.empty() ? nullptr : &st, mems.empty() ? nullptr : &f);
  solve();
  const double norm = solution.l2_norm();
  if (!std::isfinite(norm)) {
    solution = before;
    return fail("the velocity is not finite after the linear solve");
  }
  if (!mems.empty()) {
    const membrane::Nodes u = interpolate(st);
    const double step_max = (dt * u).colwise().norm().maxCoeff();
    if (!(step_max < num.h_min)) {
      solution = before;
      return fail("a membrane node would move " + std::to_string(step_max * 1e6) +
                  " um in one step, more than the smallest cell (" + std::to_string(num.h_min * 1e6) + " um)");
    }
    const membrane::Nodes x_new = x + dt * u;
    if (auto inside = in_the_wall(x_new, "would be")) {
      solution = before;
      return fail(*inside);
    }
    // The bounds of the SPH check and of the stress suite's independent
    // checks: the model holds the area to 0.01 % (the stress suite's worst
    // completed run drifted 0.17 %), so 5 % means the coupling has failed (the
    // combined grid's run 72, G x5 at twice the step without the band, drifted
    // 5.6 % under the earlier 20 % bound, docs/STABILITY.md).
    for (std::size_t c = 0; c < mems.size(); ++c) {
      const membrane::Nodes xc = mems.size() > 1 ? block(x_new, c) : x_new;
      const std::string who = mems.size() > 1 ? "cell " + std::to_string(c) + "'s" : std::string("the cell's");
      const auto& par = mems[c].parameters();
      const double area_ratio = membrane::area(xc) / par.area_target;
      if (!(std::abs(area_ratio - 1.0) < 0.05)) {
        solution = before;
        return fail(who + " area would reach " + std::to_string(100 * area_ratio) +
                    " % of s_e (bound: 95-105 %): the membrane has lost its integrity");
      }
      const double perimeter_ratio = membrane::perimeter(xc) / (par.nodes * par.l0);
      if (!(std::abs(perimeter_ratio - 1.0) < 0.25)) {
        solution = before;
        return fail(who + " perimeter would reach " + std::to_string(100 * perimeter_ratio) +
                    " % of N l0 (bound: 75-125 %)");
      }
    }
    x = x_new;
    v = u;
    refresh_blocks();
  }
  ghosted = solution;
  ghosted.update_ghost_values();
  t += dt;
  ++n_steps;
  return std::nullopt;
}

// ---- Solver ----------------------------------------------------------------------

Solver::Solver(const cases::Scene& scene, MPI_Comm comm) : impl_(std::make_unique<Impl>(scene, comm)) {}
Solver::~Solver() = default;
std::optional<Failure> Solver::step() { return impl_->step(); }
double Solver::time() const { return impl_->t; }
long Solver::steps() const { return impl_->n_steps; }
const IbNumbers& Solver::numbers() const { return impl_->num; }
const cases::ChannelGeometry& Solver::channel() const { return impl_->channel; }
const membrane::Nodes* Solver::cell() const {
  if (impl_->mems.empty()) return nullptr;
  return impl_->mems.size() > 1 ? &impl_->blocks[0] : &impl_->x;
}
std::vector<const membrane::Nodes*> Solver::cells() const {
  std::vector<const membrane::Nodes*> out;
  if (impl_->mems.size() == 1) out.push_back(&impl_->x);
  for (const membrane::Nodes& b : impl_->blocks) out.push_back(&b);
  return out;
}
std::vector<double> Solver::cell_velocities() const {
  std::vector<double> out;
  for (std::size_t c = 0; c < impl_->mems.size(); ++c)
    out.push_back(membrane::mean_velocity(impl_->block(impl_->v, c)).x());
  return out;
}
const membrane::Nodes& Solver::node_velocity() const { return impl_->v; }
double Solver::factorisation_seconds() const { return impl_->factor_s; }
long Solver::factorisations() const { return impl_->n_factor; }
int Solver::adaptations() const { return impl_->adaptations; }

FlowDiagnostics Solver::diagnostics() const {
  const Impl& m = *impl_;
  double umax2 = 0.0, ux = 0.0, vol = 0.0, ke = 0.0, div2 = 0.0;
  const unsigned nq = m.quad.size();
  const unsigned nd = m.fe.n_dofs_per_cell();
  std::vector<double> ul(nd);
  for (const auto& cc : m.cache) {
    for (unsigned i = 0; i < nd; ++i) ul[i] = m.ghosted[cc.dofs[i]];
    for (unsigned q = 0; q < nq; ++q) {
      double u[2] = {0, 0}, div = 0;
      for (unsigned i = 0; i < nd; ++i) {
        const auto [c, a] = m.vel_dofs[i];
        if (c > 1) continue;
        u[c] += ul[i] * m.base_phi[q * m.n_scalar + a];
        div += ul[i] * cc.grad[q * m.n_scalar + a][c];
      }
      const double w = cc.jxw[q];
      umax2 = std::max(umax2, u[0] * u[0] + u[1] * u[1]);
      ux += w * u[0];
      vol += w;
      ke += w * 0.5 * m.rho * (u[0] * u[0] + u[1] * u[1]);
      div2 += w * div * div;
    }
  }
  FlowDiagnostics d;
  d.u_max = std::sqrt(Utilities::MPI::max(umax2, m.comm));
  d.u_mean = Utilities::MPI::sum(ux, m.comm) / Utilities::MPI::sum(vol, m.comm);
  d.kinetic_energy = Utilities::MPI::sum(ke, m.comm);
  d.divergence_l2 = std::sqrt(Utilities::MPI::sum(div2, m.comm));
  return d;
}

Eigen::Vector2d Solver::probe_velocity(const Eigen::Vector2d& q) const {
  const Impl& m = *impl_;
  const Point<2> p(m.channel.wrap_x(q.x()), q.y());
  double u[3] = {0, 0, 0};  // u, v, found
  if (const auto found = m.locate(p)) {
    std::vector<dof_t> dofs(m.fe.n_dofs_per_cell());
    found->first->get_dof_indices(dofs);
    for (unsigned i = 0; i < m.fe.n_dofs_per_cell(); ++i) {
      const unsigned c = m.vel_dofs[i].first;
      if (c < 2) u[c] += m.ghosted[dofs[i]] * m.fe.shape_value(i, found->second);
    }
    u[2] = 1.0;
  }
  double s[3];
  Utilities::MPI::sum(ArrayView<const double>(u, 3), m.comm, ArrayView<double>(s, 3));
  if (s[2] == 0.0) return Eigen::Vector2d::Zero();  // outside the channel
  return {s[0] / s[2], s[1] / s[2]};
}

void Solver::set_body_force(const std::function<Eigen::Vector2d(const Eigen::Vector2d&)>& f) {
  Impl& m = *impl_;
  FEValues<2> fv(m.mapping, m.fe, m.quad, update_values | update_quadrature_points | update_JxW_values);
  const FEValuesExtractors::Vector vel(0);
  const unsigned n = m.fe.n_dofs_per_cell();
  Vector<double> cf(n);
  std::vector<dof_t> dofs(n);
  m.forcing = 0.0;
  for (const auto& cell : m.dof.active_cell_iterators()) {
    if (!cell->is_locally_owned()) continue;
    fv.reinit(cell);
    cf = 0;
    for (unsigned q = 0; q < m.quad.size(); ++q) {
      const Point<2>& p = fv.quadrature_point(q);
      const Eigen::Vector2d fq = f({p[0], p[1]});
      for (unsigned i = 0; i < n; ++i) {
        const Tensor<1, 2> phi = fv[vel].value(i, q);
        cf(i) += fv.JxW(q) * (fq.x() * phi[0] + fq.y() * phi[1]);
      }
    }
    cell->get_dof_indices(dofs);
    m.constraints.distribute_local_to_global(cf, dofs, m.forcing);
  }
  m.forcing.compress(VectorOperation::add);
}

void Solver::set_cell(const membrane::Nodes& x) {
  if (impl_->mems.empty() || x.cols() != impl_->x.cols()) throw std::invalid_argument("set_cell: node count differs");
  impl_->x = x;
  impl_->refresh_blocks();
}

double Solver::velocity_error_l2(const std::function<Eigen::Vector2d(const Eigen::Vector2d&)>& exact) const {
  const Impl& m = *impl_;
  const QGauss<2> q(static_cast<unsigned>(m.scene.ib.degree + 2));
  FEValues<2> fv(m.mapping, m.fe, q, update_values | update_quadrature_points | update_JxW_values);
  const FEValuesExtractors::Vector vel(0);
  std::vector<Tensor<1, 2>> uh(q.size());
  double e2 = 0.0;
  for (const auto& cell : m.dof.active_cell_iterators()) {
    if (!cell->is_locally_owned()) continue;
    fv.reinit(cell);
    fv[vel].get_function_values(m.ghosted, uh);
    for (unsigned k = 0; k < q.size(); ++k) {
      const Point<2>& p = fv.quadrature_point(k);
      const Eigen::Vector2d u = exact({p[0], p[1]});
      e2 += fv.JxW(k) * ((uh[k][0] - u.x()) * (uh[k][0] - u.x()) + (uh[k][1] - u.y()) * (uh[k][1] - u.y()));
    }
  }
  return std::sqrt(Utilities::MPI::sum(e2, m.comm));
}

FieldFiles Solver::write_fields(const std::string& directory, const std::string& name, unsigned index) {
  Impl& m = *impl_;
  const bool root = Utilities::MPI::this_mpi_process(m.comm) == 0;
  auto file = [&](unsigned k, const char* ext) {
    char buf[64];
    std::snprintf(buf, sizeof buf, "%s_%05u%s", name.c_str(), k, ext);
    return std::string(buf);
  };
  const std::string h5 = file(index, ".h5");
  // deal.II writes these files itself: a full disk is caught before it starts (with room
  // for twice the previous snapshot's files), since HDF5 cannot recover from it mid-write.
  // The check is rank 0's, the decision every rank's (the writes below are collective).
  std::string refusal;
  if (index > 0 && root) {
    std::uintmax_t bytes = 0;
    std::error_code ec;
    for (const char* ext : {".h5", ".0.vtu", ".pvtu"}) {
      const auto size = std::filesystem::file_size(directory + "/" + file(index - 1, ext), ec);
      if (!ec) bytes += size;
    }
    try {
      io::require_space(directory, 2 * bytes, directory + "/" + h5);
    } catch (const std::exception& e) {
      refusal = e.what();
    }
  }
  if (Utilities::MPI::max(refusal.empty() ? 0 : 1, m.comm) != 0)
    throw std::runtime_error(refusal.empty() ? "cannot write the fields: no space left (rank 0 says why)" : refusal);
  DataOut<2> out;
  out.attach_dof_handler(m.dof);
  std::vector<std::string> names{"velocity", "velocity", "pressure"};
  std::vector<DataComponentInterpretation::DataComponentInterpretation> kinds{
      DataComponentInterpretation::component_is_part_of_vector,
      DataComponentInterpretation::component_is_part_of_vector, DataComponentInterpretation::component_is_scalar};
  out.add_data_vector(m.ghosted, names, DataOut<2>::type_dof_data, kinds);
  out.build_patches(m.mapping, static_cast<unsigned>(m.scene.ib.degree), DataOut<2>::curved_inner_cells);
  FieldFiles files;
  files.pvtu = out.write_vtu_with_pvtu_record(directory + "/", name, index, m.comm, 5);
  // The same snapshot as HDF5 (the Open MPI HDF5 the rest of rbcflow uses)
  // with an XDMF time series over all snapshots so far: name.xdmf.
  DataOutBase::DataOutFilter filter(DataOutBase::DataOutFilterFlags(true, true));
  out.write_filtered_data(filter);
  out.write_hdf5_parallel(filter, directory + "/" + h5, m.comm);
  if (root) {
    io::annotate_hdf5(directory + "/" + h5, {{"method", "ib"}, {"case", m.case_text}},
                      {{"nodes", "m"}, {"cells", "1"}, {"velocity", "m/s"}, {"pressure", "Pa"}});
  }
  files.xdmf_entry = out.create_xdmf_entry(filter, h5, m.t, m.comm).get_xdmf_content(3, ReferenceCells::Quadrilateral);
  return files;
}

SolverState Solver::state() const {
  const Impl& m = *impl_;
  SolverState s;
  s.time = m.t;
  s.steps = m.n_steps;
  if (!m.mems.empty()) {
    s.x = m.x;
    s.v = m.v;
    s.x_at_adapt = m.x_at_adapt;
  }
  s.band_fits = m.band_fits;
  s.dofs = m.dof.n_dofs();
  s.ranks = m.ranks;
  // Each rank contributes its own unknowns, zero elsewhere: the sums on rank 0 are exact.
  const std::size_t n = m.dof.n_dofs();
  std::map<dof_t, Point<2>> points;
  DoFTools::map_dofs_to_support_points(m.mapping, m.dof, points);
  std::vector<double> mine(4 * n, 0.0);  // value, x, y, component
  for (const auto& [i, c] : m.owned_components(3)) {
    mine[i] = m.solution[i];
    mine[n + i] = points.at(i)[0];
    mine[2 * n + i] = points.at(i)[1];
    mine[3 * n + i] = c;
  }
  std::vector<double> all(m.rank == 0 ? 4 * n : 0);
  MPI_Reduce(mine.data(), all.data(), static_cast<int>(mine.size()), MPI_DOUBLE, MPI_SUM, 0, m.comm);
  if (m.rank == 0) {
    s.solution.assign(all.begin(), all.begin() + static_cast<long>(n));
    s.support_x.assign(all.begin() + static_cast<long>(n), all.begin() + static_cast<long>(2 * n));
    s.support_y.assign(all.begin() + static_cast<long>(2 * n), all.begin() + static_cast<long>(3 * n));
    s.component.assign(all.begin() + static_cast<long>(3 * n), all.end());
  }
  return s;
}

void Solver::restore(const SolverState& s) {
  Impl& m = *impl_;
  if (m.mems.empty() != (s.x.cols() == 0) || (!m.mems.empty() && s.x.cols() != m.x.cols())) {
    throw std::runtime_error("the checkpoint's membrane does not match the case's");
  }
  // Replay every re-fit of the band from the initial mesh, as the run did them:
  // the same flags in the same order give the same mesh, cell order and numbering.
  for (const membrane::Nodes& fit : s.band_fits) {
    m.x = fit;
    m.mark_for_membrane();
    m.tria.prepare_coarsening_and_refinement();
    m.tria.execute_coarsening_and_refinement();
  }
  m.band_fits = s.band_fits;
  m.adaptations = static_cast<int>(s.band_fits.size());
  if (!s.band_fits.empty()) {
    m.setup_dofs();
    m.rebuild_for_mesh();
  }
  if (s.dofs != m.dof.n_dofs() || s.solution.size() != m.dof.n_dofs()) {
    throw std::runtime_error("the checkpoint has " + std::to_string(s.solution.size()) + " unknowns (of " +
                             std::to_string(s.dofs) + "), the replayed mesh " + std::to_string(m.dof.n_dofs()) +
                             " (corrupt, or another version)");
  }
  if (s.ranks == m.ranks) {
    // The same partition: the same numbering.
    for (const dof_t i : m.owned) m.solution[i] = s.solution[i];
  } else {
    // Another partition numbers the unknowns differently: find each velocity
    // unknown by component and support point (bucketed on a grid far finer
    // than a cell; a point computed from another cell may differ in its last
    // bits, so the neighbouring buckets are searched too). The pressure is not
    // carried over: a step's right-hand side needs the velocity only.
    if (s.support_x.size() != s.dofs || s.support_y.size() != s.dofs || s.component.size() != s.dofs) {
      throw std::runtime_error("the checkpoint has no support points (corrupt?)");
    }
    const double q = 1e-6 * m.num.h_min;
    auto key = [q](int c, double x, double y) {
      return std::tuple<int, long long, long long>(c, std::llround(x / q), std::llround(y / q));
    };
    std::map<std::tuple<int, long long, long long>, double> by_point;
    for (std::size_t i = 0; i < s.dofs; ++i) {
      const int c = static_cast<int>(s.component[i]);
      if (c < 2) by_point[key(c, s.support_x[i], s.support_y[i])] = s.solution[i];
    }
    std::map<dof_t, Point<2>> points;
    DoFTools::map_dofs_to_support_points(m.mapping, m.dof, points);
    auto lookup = [&](int c, const Point<2>& p) -> std::optional<double> {
      const auto [kc, kx, ky] = key(c, p[0], p[1]);
      for (long long dx = -1; dx <= 1; ++dx) {
        for (long long dy = -1; dy <= 1; ++dy) {
          if (const auto it = by_point.find({kc, kx + dx, ky + dy}); it != by_point.end()) return it->second;
        }
      }
      return std::nullopt;
    };
    for (const auto& [i, c] : m.owned_components(2)) {
      const Point<2>& p = points.at(i);
      const std::optional<double> found = lookup(static_cast<int>(c), p);
      if (!found) {
        throw std::runtime_error("no unknown in the checkpoint at (" + std::to_string(p[0] * 1e6) + ", " +
                                 std::to_string(p[1] * 1e6) + ") um (corrupt, or another mesh)");
      }
      m.solution[i] = *found;
    }
  }
  m.solution.compress(VectorOperation::insert);
  if (s.ranks != m.ranks) m.constraints.distribute(m.solution);
  m.ghosted = m.solution;
  m.ghosted.update_ghost_values();
  if (!m.mems.empty()) {
    m.x = s.x;
    m.v = s.v;
    m.x_at_adapt = s.x_at_adapt;
    m.refresh_blocks();
  }
  m.t = s.time;
  m.n_steps = s.steps;
}

}  // namespace rbc::ib

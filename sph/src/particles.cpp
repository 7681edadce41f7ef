#include <rbc/sph/particles.hpp>

namespace rbc::sph {

void ParticleArrays::resize(int n) {
  const auto s = static_cast<std::size_t>(n);
  for (auto* v : reals()) v->resize(s, 0.0);
  kind.resize(s, Kind::plasma);
  id.resize(s, 0);
}

namespace {
template <class T>
void permute(std::vector<T>& v, const std::vector<int>& order, std::vector<T>& scratch) {
  scratch.resize(order.size());
  for (std::size_t k = 0; k < order.size(); ++k) scratch[k] = v[static_cast<std::size_t>(order[k])];
  std::copy(scratch.begin(), scratch.end(), v.begin());
}
}  // namespace

void ParticleArrays::permute_prefix(const std::vector<int>& order) {
  const auto r = reals();
  const int nr = static_cast<int>(r.size());
#pragma omp parallel
  {
    std::vector<double> sd;
#pragma omp for schedule(static) nowait
    for (int k = 0; k < nr; ++k) permute(*r[static_cast<std::size_t>(k)], order, sd);
#pragma omp single nowait
    {
      std::vector<Kind> sk;
      permute(kind, order, sk);
    }
#pragma omp single nowait
    {
      std::vector<int> si;
      permute(id, order, si);
    }
  }
}

}  // namespace rbc::sph

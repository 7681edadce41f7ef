#include <rbc/membrane/contact.hpp>
#include <rbc/membrane/metrics.hpp>

#include <algorithm>
#include <cmath>
#include <limits>

namespace rbc::membrane {

namespace {

struct Box {
  double x0, y0, x1, y1;
};

Box box_of(const Nodes& x, double grow) {
  return {x.row(0).minCoeff() - grow, x.row(1).minCoeff() - grow, x.row(0).maxCoeff() + grow,
          x.row(1).maxCoeff() + grow};
}

bool meet(const Box& a, const Box& b, double shift) {
  return a.x0 <= b.x1 + shift && b.x0 + shift <= a.x1 && a.y0 <= b.y1 && b.y0 <= a.y1;
}

// Nearest point of ring b (shifted) to p: distance, segment k and parameter t.
struct Foot {
  double d2 = std::numeric_limits<double>::infinity();
  int k = -1;
  double t = 0.0;
};

Foot nearest_on_ring(const Nodes& b, double shift, double px, double py) {
  Foot best;
  const int n = static_cast<int>(b.cols());
  for (int k = 0; k < n; ++k) {
    const int l = (k + 1) % n;
    const double ax = b(0, k) + shift, ay = b(1, k);
    const double ex = b(0, l) - b(0, k), ey = b(1, l) - b(1, k);
    const double t = segment_parameter(px - ax, py - ay, ex, ey);
    const double rx = px - ax - t * ex, ry = py - ay - t * ey;
    const double d2 = rx * rx + ry * ry;
    if (d2 < best.d2) best = {d2, k, t};
  }
  return best;
}

// a's nodes (inside b's grown box) off b's segments.
void push_off(const Nodes& a, const Nodes& b, double shift, const Box& b_box, const ContactLaw& law, Nodes* fa,
              Nodes* fb, ContactStats& s) {
  const int n = static_cast<int>(a.cols());
  for (int i = 0; i < n; ++i) {
    const double px = a(0, i), py = a(1, i);
    if (px < b_box.x0 + shift || px > b_box.x1 + shift || py < b_box.y0 || py > b_box.y1) continue;
    const Foot foot = nearest_on_ring(b, shift, px, py);
    const double d = std::sqrt(foot.d2);
    if (s.min_distance < 0.0 || d < s.min_distance) s.min_distance = d;
    if (!(d < law.range) || d <= 0.0) continue;
    const int l = (foot.k + 1) % static_cast<int>(b.cols());
    const double qx = (1.0 - foot.t) * b(0, foot.k) + foot.t * b(0, l) + shift;
    const double qy = (1.0 - foot.t) * b(1, foot.k) + foot.t * b(1, l);
    const double u = 1.0 - d / law.range;
    const double mag = law.strength * u * u / d;
    const double fx = mag * (px - qx), fy = mag * (py - qy);
    ++s.contacts;
    s.energy += law.strength * law.range / 3.0 * u * u * u;
    if (fa != nullptr) {
      (*fa)(0, i) += fx;
      (*fa)(1, i) += fy;
    }
    if (fb != nullptr) {
      (*fb)(0, foot.k) -= (1.0 - foot.t) * fx;
      (*fb)(1, foot.k) -= (1.0 - foot.t) * fy;
      (*fb)(0, l) -= foot.t * fx;
      (*fb)(1, l) -= foot.t * fy;
    }
  }
}

}  // namespace

double nearest_image_shift(const Nodes& a, const Nodes& b, double period) {
  if (!(period > 0.0)) return 0.0;
  const double ca = 0.5 * (a.row(0).minCoeff() + a.row(0).maxCoeff());
  const double cb = 0.5 * (b.row(0).minCoeff() + b.row(0).maxCoeff());
  return period * std::round((ca - cb) / period);
}

double ring_distance(const Nodes& a, const Nodes& b, double shift) {
  double best = std::numeric_limits<double>::infinity();
  for (int i = 0; i < a.cols(); ++i) best = std::min(best, nearest_on_ring(b, shift, a(0, i), a(1, i)).d2);
  for (int i = 0; i < b.cols(); ++i) best = std::min(best, nearest_on_ring(a, -shift, b(0, i), b(1, i)).d2);
  return std::sqrt(best);
}

std::optional<std::pair<int, int>> ring_crossing(const Nodes& a, const Nodes& b, double shift) {
  auto orient = [](double px, double py, double qx, double qy, double rx, double ry) {
    return (qx - px) * (ry - py) - (qy - py) * (rx - px);
  };
  const int na = static_cast<int>(a.cols()), nb = static_cast<int>(b.cols());
  for (int k = 0; k < na; ++k) {
    const double ax = a(0, k), ay = a(1, k), bx = a(0, (k + 1) % na), by = a(1, (k + 1) % na);
    for (int l = 0; l < nb; ++l) {
      const double cx = b(0, l) + shift, cy = b(1, l), dx = b(0, (l + 1) % nb) + shift, dy = b(1, (l + 1) % nb);
      if (orient(ax, ay, bx, by, cx, cy) * orient(ax, ay, bx, by, dx, dy) < 0 &&
          orient(cx, cy, dx, dy, ax, ay) * orient(cx, cy, dx, dy, bx, by) < 0)
        return std::pair{k, l};
    }
  }
  return std::nullopt;
}

bool ring_contains(const Nodes& x, double px, double py) {
  bool inside = false;
  const int n = static_cast<int>(x.cols());
  for (int k = 0, j = n - 1; k < n; j = k++) {
    const double yk = x(1, k), yj = x(1, j);
    if ((yk > py) != (yj > py) && px < (x(0, j) - x(0, k)) * (py - yk) / (yj - yk) + x(0, k)) inside = !inside;
  }
  return inside;
}

std::vector<double> near_image_shifts(const Nodes& a, const Nodes& b, double period) {
  if (!(period > 0.0)) return {0.0};
  const double base = nearest_image_shift(a, b, period);
  return {base - period, base, base + period};
}

namespace {

/// The distance between the bounding boxes of ring a and ring b shifted by s in x (0 where they overlap).
double box_gap(const Nodes& a, const Nodes& b, double s) {
  const double gx =
      std::max({0.0, a.row(0).minCoeff() - (b.row(0).maxCoeff() + s), b.row(0).minCoeff() + s - a.row(0).maxCoeff()});
  const double gy =
      std::max({0.0, a.row(1).minCoeff() - b.row(1).maxCoeff(), b.row(1).minCoeff() - a.row(1).maxCoeff()});
  return std::hypot(gx, gy);
}

}  // namespace

double periodic_ring_distance(const Nodes& a, const Nodes& b, double period, double within) {
  double best = std::numeric_limits<double>::infinity();
  for (const double s : near_image_shifts(a, b, period)) {
    // The boxes' distance bounds the rings': an image that cannot come nearer is not looked at node by node.
    if (box_gap(a, b, s) >= std::min(within, best)) continue;
    best = std::min(best, ring_distance(a, b, s));
  }
  return best;
}

std::optional<std::pair<int, int>> periodic_ring_crossing(const Nodes& a, const Nodes& b, double period) {
  for (const double s : near_image_shifts(a, b, period))
    if (const auto cross = ring_crossing(a, b, s)) return cross;
  return std::nullopt;
}

bool periodic_rings_overlap(const Nodes& a, const Nodes& b, double period) {
  for (const double s : near_image_shifts(a, b, period)) {
    if (box_gap(a, b, s) > 0.0) continue;  // disjoint boxes: neither crossing nor containment
    if (ring_crossing(a, b, s) || ring_contains(a, b(0, 0) + s, b(1, 0)) || ring_contains(b, a(0, 0) - s, a(1, 0)))
      return true;
  }
  return false;
}

ContactStats add_contact_forces(const std::vector<const Nodes*>& x, double period, const ContactLaw& law,
                                const std::vector<Nodes*>& f) {
  ContactStats s;
  const std::size_t n = x.size();
  std::vector<Box> boxes(n);
  for (std::size_t i = 0; i < n; ++i) boxes[i] = box_of(*x[i], 0.5 * law.range);
  for (std::size_t i = 0; i < n; ++i) {
    for (std::size_t j = i + 1; j < n; ++j) {
      for (const double shift : near_image_shifts(*x[i], *x[j], period)) {
        if (!meet(boxes[i], boxes[j], shift)) continue;  // the cell-level test: far apart, no node work
        ++s.ring_pairs;
        const Box bj = box_of(*x[j], law.range), bi = box_of(*x[i], law.range);
        push_off(*x[i], *x[j], shift, bj, law, f.empty() ? nullptr : f[i], f.empty() ? nullptr : f[j], s);
        push_off(*x[j], *x[i], -shift, bi, law, f.empty() ? nullptr : f[j], f.empty() ? nullptr : f[i], s);
      }
    }
  }
  return s;
}

ContactStats add_wall_contact_forces(const Nodes& x, const std::function<WallDistance(const Eigen::Vector2d&)>& wall,
                                     const ContactLaw& law, Nodes& f) {
  ContactStats s;
  for (Eigen::Index k = 0; k < x.cols(); ++k) {
    const WallDistance w = wall(x.col(k));
    if (s.min_distance < 0.0 || w.distance < s.min_distance) s.min_distance = w.distance;
    if (!(w.distance < law.range)) continue;
    const double u = 1.0 - w.distance / law.range;
    f.col(k) += law.strength * u * u * w.normal;
    ++s.contacts;
    s.energy += law.strength * law.range / 3.0 * u * u * u;
  }
  return s;
}

}  // namespace rbc::membrane

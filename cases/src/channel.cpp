#include <rbc/cases/channel.hpp>
#include <rbc/cases/periodic.hpp>

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

namespace rbc::cases {

namespace {

// Endpoint of a piece at its x_begin / x_end on the upper wall.
double piece_y(const WallPiece& w, double x) {
  switch (w.kind) {
    case WallPiece::Kind::line:
      return w.y;
    case WallPiece::Kind::arc_centre_below: {
      const double dx = x - w.centre.x();
      return w.centre.y() + std::sqrt(std::max(0.0, w.radius * w.radius - dx * dx));
    }
    case WallPiece::Kind::arc_centre_above: {
      const double dx = x - w.centre.x();
      return w.centre.y() - std::sqrt(std::max(0.0, w.radius * w.radius - dx * dx));
    }
  }
  return w.y;
}

// The point of a piece nearest to p and its distance from p.
struct PieceFoot {
  double distance;
  Eigen::Vector2d point;
};

PieceFoot foot_on_piece(const WallPiece& w, const Eigen::Vector2d& p) {
  if (w.kind == WallPiece::Kind::line) {
    const Eigen::Vector2d f(std::clamp(p.x(), w.x_begin, w.x_end), w.y);
    return {(p - f).norm(), f};
  }
  const Eigen::Vector2d q = p - w.centre;
  const double qn = q.norm();
  if (qn > 0.0) {
    const Eigen::Vector2d foot = w.centre + (w.radius / qn) * q;
    const bool upper_half = foot.y() >= w.centre.y();
    const bool right_half = (w.kind == WallPiece::Kind::arc_centre_below) == upper_half;
    if (right_half && foot.x() >= w.x_begin && foot.x() <= w.x_end) return {std::abs(qn - w.radius), foot};
  }
  const Eigen::Vector2d a(w.x_begin, piece_y(w, w.x_begin));
  const Eigen::Vector2d b(w.x_end, piece_y(w, w.x_end));
  const double da = (p - a).norm(), db = (p - b).norm();
  return da <= db ? PieceFoot{da, a} : PieceFoot{db, b};
}

// The piece's unit normal at its point f, pointing into the fluid (below the
// upper wall): towards an arc's centre below the wall, away from one above it.
Eigen::Vector2d normal_on_piece(const WallPiece& w, const Eigen::Vector2d& f) {
  if (w.kind == WallPiece::Kind::line) return {0.0, -1.0};
  const Eigen::Vector2d r = (f - w.centre).normalized();
  return w.kind == WallPiece::Kind::arc_centre_below ? Eigen::Vector2d(-r) : r;
}

double distance_to_piece(const WallPiece& w, const Eigen::Vector2d& p) { return foot_on_piece(w, p).distance; }

}  // namespace

ChannelGeometry::ChannelGeometry(const ChannelParams& p) : params_(p) {
  length_ = p.length;
  h1_ = p.height_inlet;
  h3_ = h1_;
  if (!(length_ > 0.0) || !(h1_ > 0.0)) throw std::invalid_argument("channel length and height must be positive");
  if (p.shape == ChannelShape::straight) {
    pieces_.push_back({WallPiece::Kind::line, 0.0, length_, 0.5 * h1_, Eigen::Vector2d::Zero(), 0.0});
    return;
  }
  stenosed_ = true;
  const double h2 = p.height_outlet;
  transition_ = 0.5 * (length_ - p.l1 - p.l2 - p.l3 - p.l4);
  const double lt = transition_;
  if (!(lt > 0.0)) throw std::invalid_argument("segments l1+l2+l3+l4 leave no room for the transitions");

  // Each transition is an S of two tangent arcs (radii ra, rb) turning by α:
  // horizontal span (ra+rb) sin α = L_t, vertical drop (ra+rb)(1 − cos α) = δ.
  double ra_in = p.r1, rb_in = p.r2, ra_out = p.r3, rb_out = p.r4;
  if (p.throat_height) {
    h3_ = *p.throat_height;
    const double d_in = 0.5 * (h1_ - h3_);
    const double d_out = 0.5 * (h2 - h3_);
    if (!(d_in > 0.0) || !(d_out > 0.0))
      throw std::invalid_argument("throat height must be below the inlet and outlet heights");
    const double r_in = (lt * lt + d_in * d_in) / (2.0 * d_in);  // R = (L_t² + δ²)/(2δ)
    const double r_out = (lt * lt + d_out * d_out) / (2.0 * d_out);
    ra_in = rb_in = 0.5 * r_in;
    ra_out = rb_out = 0.5 * r_out;
  }
  const double rin = ra_in + rb_in;
  const double rout = ra_out + rb_out;
  if (lt > rin || lt > rout) throw std::invalid_argument("arc radii too small to span the transition length");
  alpha_in_ = std::asin(lt / rin);
  const double alpha_out = std::asin(lt / rout);
  const double delta_in = rin * (1.0 - std::cos(alpha_in_));
  const double delta_out = rout * (1.0 - std::cos(alpha_out));
  h3_ = h1_ - 2.0 * delta_in;
  const double h3_exit = h2 - 2.0 * delta_out;
  if (!(h3_ > 0.0)) throw std::invalid_argument("the throat closes (h3 <= 0)");
  if (std::abs(h3_exit - h3_) > 1e-9 * h1_)
    throw std::invalid_argument("entry and exit transitions reach different throat heights");
  params_.r1 = ra_in;
  params_.r2 = rb_in;
  params_.r3 = ra_out;
  params_.r4 = rb_out;
  params_.throat_height = h3_;

  const double xa = p.l1 + p.l2;
  x_stenosis_begin_ = xa;
  x_throat_begin_ = xa + lt;
  x_throat_end_ = x_throat_begin_ + p.l3;
  x_stenosis_end_ = x_throat_end_ + lt;
  const double s_in = std::sin(alpha_in_), s_out = std::sin(alpha_out);
  using K = WallPiece::Kind;
  pieces_.push_back({K::line, 0.0, xa, 0.5 * h1_, Eigen::Vector2d::Zero(), 0.0});
  pieces_.push_back({K::arc_centre_below, xa, xa + ra_in * s_in, 0.0, {xa, 0.5 * h1_ - ra_in}, ra_in});
  pieces_.push_back(
      {K::arc_centre_above, xa + ra_in * s_in, x_throat_begin_, 0.0, {x_throat_begin_, 0.5 * h3_ + rb_in}, rb_in});
  pieces_.push_back({K::line, x_throat_begin_, x_throat_end_, 0.5 * h3_, Eigen::Vector2d::Zero(), 0.0});
  pieces_.push_back({K::arc_centre_above,
                     x_throat_end_,
                     x_throat_end_ + ra_out * s_out,
                     0.0,
                     {x_throat_end_, 0.5 * h3_ + ra_out},
                     ra_out});
  pieces_.push_back({K::arc_centre_below,
                     x_throat_end_ + ra_out * s_out,
                     x_stenosis_end_,
                     0.0,
                     {x_stenosis_end_, 0.5 * h2 - rb_out},
                     rb_out});
  pieces_.push_back({K::line, x_stenosis_end_, length_, 0.5 * h2, Eigen::Vector2d::Zero(), 0.0});
}

double ChannelGeometry::wrap_x(double x) const { return wrap_periodic(x, length_); }

double ChannelGeometry::half_height(double x) const {
  x = wrap_x(x);
  for (const auto& w : pieces_) {
    if (x <= w.x_end) return piece_y(w, x);
  }
  return piece_y(pieces_.back(), x);
}

double ChannelGeometry::distance_to_upper(const Eigen::Vector2d& p) const {
  double d = std::numeric_limits<double>::infinity();
  for (const double shift : {-length_, 0.0, length_}) {
    const Eigen::Vector2d q(p.x() - shift, p.y());
    for (const auto& w : pieces_) d = std::min(d, distance_to_piece(w, q));
  }
  return d;
}

double ChannelGeometry::signed_distance(const Eigen::Vector2d& p) const {
  // Symmetric about y = 0: the nearest wall of (x, y) is the upper wall of (x, |y|).
  const Eigen::Vector2d q(wrap_x(p.x()), std::abs(p.y()));
  const double d = distance_to_upper(q);
  return q.y() < half_height(q.x()) ? d : -d;
}

ChannelGeometry::WallFoot ChannelGeometry::nearest_wall(const Eigen::Vector2d& p) const {
  // The upper wall of (x, |y|), as signed_distance measures it, mirrored back for y < 0.
  const Eigen::Vector2d q(wrap_x(p.x()), std::abs(p.y()));
  const double shift0 = p.x() - q.x();  // back to p's own periodic image
  double best = std::numeric_limits<double>::infinity(), best_shift = 0.0;
  const WallPiece* piece = nullptr;
  Eigen::Vector2d foot{0.0, 0.0};  // in the piece's own frame
  for (const double shift : {-length_, 0.0, length_}) {
    const Eigen::Vector2d qs(q.x() - shift, q.y());
    for (const auto& w : pieces_) {
      const PieceFoot f = foot_on_piece(w, qs);
      if (f.distance < best) {
        best = f.distance;
        best_shift = shift;
        piece = &w;
        foot = f.point;
      }
    }
  }
  WallFoot out;
  out.normal = normal_on_piece(*piece, foot);
  out.point = Eigen::Vector2d(foot.x() + best_shift + shift0, foot.y());
  if (p.y() < 0.0) {
    out.point.y() = -out.point.y();
    out.normal.y() = -out.normal.y();
  }
  out.distance = q.y() < half_height(q.x()) ? best : -best;  // signed_distance(p), without its second search
  return out;
}

std::vector<Eigen::Vector2d> ChannelGeometry::upper_outline(int n) const {
  std::vector<Eigen::Vector2d> pts;
  pts.reserve(static_cast<std::size_t>(n));
  for (int i = 0; i < n; ++i) {
    const double x = length_ * i / (n - 1);
    pts.emplace_back(x, half_height(std::min(x, std::nextafter(length_, 0.0))));
  }
  return pts;
}

double poiseuille_u_max(double gradient, double height, double viscosity) {
  return gradient * height * height / (8.0 * viscosity);  // MODEL.md §2
}

}  // namespace rbc::cases

#include "ldimesh/refine_samples.h"

#include <omp.h>

#include <algorithm>
#include <cmath>
#include <limits>

#include "ldimesh/distance.h"

namespace hpv::ldi::refine {

double predict_depth(const CellMesh& cm, const Lattice& lat, int e, long U, long V) {
  const RefineVertex& x = cm.vert[e];
  const Ldi& l = lat.ldi(x.axis);
  const double d = cm.pos[e][x.axis];
  const Vec3d& n = x.normal;
  // As the preview's prediction: a tangent plane almost parallel to the ray says nothing.
  if (std::fabs(n[x.axis]) < 1e-3) return d;
  const double du = lat.u(x.axis, U) - lat.u(x.axis, x.U), dv = lat.v(x.axis, V) - lat.v(x.axis, x.V);
  return d - (n[l.u_axis()] * du + n[l.v_axis()] * dv) / n[x.axis];
}

namespace {

// Resizes v to n, doubling its capacity when it runs out.
template <class T>
void grow_to(std::vector<T>& v, std::size_t n) {
  if (n > v.capacity()) v.reserve(std::max(n, 2 * v.capacity()));
  v.resize(n);
}

// What the valid neighbours of a request predict.
struct Prediction {
  int valid = 0;
  double depth = 0;  // mean predicted depth
  Vec3d normal;      // mean normal of the valid neighbours (all of them where none is valid)
  Vec3d mean;        // mean position of all neighbours
};

Prediction predict(const CellMesh& cm, const Lattice& lat, const SampleRequest& r) {
  Prediction p;
  Vec3d all;
  for (int k = 0; k < r.count; ++k) {
    const int e = r.from[k];
    p.mean = p.mean + cm.pos[e];
    all = all + cm.vert[e].normal;
    if (!cm.vert[e].valid) continue;
    ++p.valid;
    p.depth += predict_depth(cm, lat, e, r.U, r.V);
    p.normal = p.normal + cm.vert[e].normal;
  }
  p.mean = p.mean * (1.0 / r.count);
  if (p.valid) p.depth /= p.valid;
  p.normal = normalize(p.valid ? p.normal : all);
  return p;
}

// The two-sided prediction error of crossing s against the valid neighbours (mean over them), or
// +inf where s faces the other way than one of them (entering versus leaving crossings).
double match_cost(const CellMesh& cm, const Lattice& lat, const SampleRequest& r, const LdiSample& s) {
  const Ldi& l = lat.ldi(r.axis);
  double cost = 0;
  int n = 0;
  for (int k = 0; k < r.count; ++k) {
    const int e = r.from[k];
    const RefineVertex& x = cm.vert[e];
    if (!x.valid) continue;
    if (dot(s.normal, x.normal) <= 0) return std::numeric_limits<double>::infinity();
    // s's tangent plane, evaluated at e's ray, against e's depth; and e's plane at s's ray.
    double back = s.depth;
    if (std::fabs(s.normal[r.axis]) >= 1e-3) {
      const double du = lat.u(r.axis, x.U) - lat.u(r.axis, r.U), dv = lat.v(r.axis, x.V) - lat.v(r.axis, r.V);
      back = s.depth - (s.normal[l.u_axis()] * du + s.normal[l.v_axis()] * dv) / s.normal[r.axis];
    }
    cost += std::fabs(back - cm.pos[e][r.axis]) + std::fabs(predict_depth(cm, lat, e, r.U, r.V) - s.depth);
    ++n;
  }
  return n ? cost / n : std::numeric_limits<double>::infinity();
}

}  // namespace

std::vector<int> resolve_samples(CellMesh& cm, const std::vector<SampleRequest>& req, const SampleContext& ctx,
                                 RefineStats* st) {
  const Lattice& lat = ctx.lat;
  const long n = long(req.size());
  const int threads = ctx.p.threads > 0 ? ctx.p.threads : omp_get_max_threads();
  std::vector<Prediction> pred(req.size());
#pragma omp parallel for schedule(static) num_threads(threads)
  for (long i = 0; i < n; ++i) pred[i] = predict(cm, lat, req[i]);

  // One batch of segments per LDI axis, around the predicted depth (as far as the preview's
  // match limit reaches).
  std::vector<long> seg_of(req.size(), -1);
  std::vector<LdiSample> best(req.size());
  std::vector<char> found(req.size(), 0);
  for (int axis = 0; axis < 3; ++axis) {
    if (lat.of_axis[axis] < 0) continue;
    const Ldi& l = lat.ldi(axis);
    std::vector<RaySegment> segs;
    std::vector<long> owner;
    for (long i = 0; i < n; ++i) {
      if (req[i].axis != axis || !pred[i].valid) continue;
      const double reach = req[i].max_cost;
      double t0 = std::max(l.box.lo[axis], pred[i].depth - reach), t1 = std::min(l.box.hi[axis], pred[i].depth + reach);
      if (!(t0 < t1)) continue;
      segs.push_back({lat.u(axis, req[i].U), lat.v(axis, req[i].V), t0, t1});
      owner.push_back(i);
    }
    if (segs.empty()) continue;
    const double step = ctx.p.step * l.box.extent()[axis] / l.n;
    auto hits = cast_segments(ctx.src, ctx.iso, axis, segs, step, ctx.p.threads);
    st->rays += segs.size();
    ++st->batches;
    const long ns = long(segs.size());
#pragma omp parallel for schedule(dynamic, 64) num_threads(threads)
    for (long s = 0; s < ns; ++s) {
      const long i = owner[s];
      double bc = req[i].max_cost;
      for (const LdiSample& h : hits[s]) {
        double c = match_cost(cm, lat, req[i], h);
        if (c < bc) {
          bc = c;
          best[i] = h;
          found[i] = 1;
        }
      }
    }
  }

  // Without an acceptable crossing (the ray misses the sheet near a silhouette, or meets it
  // beyond the match limit across a crest): the predicted point projected onto the surface,
  // kept if it faces the neighbours' way.
  std::vector<Vec3d> snapped(req.size());
  std::vector<char> snap_ok(req.size(), 0);
#pragma omp parallel for schedule(dynamic, 64) num_threads(threads)
  for (long i = 0; i < n; ++i) {
    if (found[i] || !pred[i].valid) continue;
    const Vec3d start = lat.position(req[i].axis, req[i].U, req[i].V, pred[i].depth);
    Vec3d q;
    if (snap_to_surface(ctx.src, ctx.iso, start, req[i].reach, &q) &&
        dot(normalize(ctx.src.gradient(q)), pred[i].normal) > 0) {
      snapped[i] = q;
      snap_ok[i] = 1;
    }
  }

  // Vertices in request order: request i makes vertex base + i (filled in parallel). The arrays
  // grow geometrically (an exact reserve per batch would copy them all for every batch).
  const std::size_t base = cm.pos.size();
  grow_to(cm.pos, base + req.size());
  grow_to(cm.vert, base + req.size());
  std::vector<int> out(req.size());
  std::size_t from_ray = 0, from_snap = 0, invalid = 0;
#pragma omp parallel for schedule(static) num_threads(threads) reduction(+ : from_ray, from_snap, invalid)
  for (long i = 0; i < n; ++i) {
    const SampleRequest& r = req[i];
    RefineVertex v{r.axis, r.U, r.V, true, {}};
    Vec3d p;
    if (found[i]) {
      p = lat.position(r.axis, r.U, r.V, best[i].depth);
      v.normal = best[i].normal;
      ++from_ray;
    } else if (snap_ok[i]) {
      p = snapped[i];
      v.normal = normalize(ctx.src.gradient(p));
      ++from_snap;
    } else {
      // The stand-in lies where the neighbours predict (their mean where none is valid), so that
      // the cells around it can still be split toward the surface's boundary.
      p = pred[i].valid ? lat.position(r.axis, r.U, r.V, pred[i].depth) : pred[i].mean;
      v.valid = false;
      v.normal = pred[i].normal;
      ++invalid;
    }
    cm.pos[base + i] = p;
    cm.vert[base + i] = v;
    out[i] = int(base + i);
  }
  st->samples_ray += from_ray;
  st->samples_snapped += from_snap;
  st->samples_invalid += invalid;
  return out;
}

}  // namespace hpv::ldi::refine

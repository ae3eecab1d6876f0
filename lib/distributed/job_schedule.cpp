#include "distributed/job_schedule.h"

#include <algorithm>
#include <cmath>
#include <deque>
#include <limits>
#include <map>
#include <numeric>
#include <string>
#include <tuple>

#include "core/error.h"

namespace hpv {
namespace {

// First frame: nothing measured, so only the footprint area can rank the bricks. The absolute
// value hardly matters: the split threshold is relative to the total predicted work, and the
// speed update removes a scale common to all predictions.
constexpr double kFirstFrameWorkPerPixel = 1e-7;

// Rays scale with the footprint area, but a footprint that grew or shrank a lot since the
// measurement (the camera jumped) says little about the per-ray cost: the scaling is bounded.
constexpr double kMinAreaRatio = 0.25, kMaxAreaRatio = 4.0;

// Weight of the newest speed estimate: one noisy frame moves a speed only halfway.
constexpr double kSpeedSmoothing = 0.5;

// Dinkelbach's iteration reaches the exact ratio in a handful of steps (at most 6 in 16000
// random cases with 1-16 ranks); the cap only bounds a pathological sequence of near-ties.
constexpr int kMaxDinkelbachSteps = 50;

std::string rect_text(const PixelRect& r) {
  return "[" + std::to_string(r.x0) + "," + std::to_string(r.x1) + ")x[" + std::to_string(r.y0) +
         "," + std::to_string(r.y1) + ")";
}

std::string job_text(int brick, const PixelRect& r) {
  return "brick " + std::to_string(brick) + " rect " + rect_text(r);
}

bool finite_nonnegative(double x) { return std::isfinite(x) && x >= 0; }

// A job's identity within a frame: its brick and rect (a brick's jobs tile its footprint, so
// their rects differ).
using JobKey = std::tuple<int, int, int, int, int>;
JobKey key_of(int brick, const PixelRect& r) { return {brick, r.x0, r.y0, r.x1, r.y1}; }

// These checks run per job and frame: the message is only built when one fails.
[[noreturn]] void fail(const char* where, const std::string& what) {
  throw InputError(std::string(where) + ": " + what);
}

std::string range_text(int i, std::size_t n) {
  return std::to_string(i) + " out of range [0, " + std::to_string(n) + ")";
}

// For each timing the index of the job it measured; throws InputError unless the timings and the
// jobs match one to one.
std::vector<int> match_timings(const std::vector<Job>& jobs, const std::vector<JobTiming>& timings,
                               int ranks) {
  const char* where = "cost model update";
  std::map<JobKey, int> job_of_key;
  for (std::size_t j = 0; j < jobs.size(); ++j)
    if (!job_of_key.emplace(key_of(jobs[j].brick, jobs[j].rect), int(j)).second)
      fail(where, "job " + job_text(jobs[j].brick, jobs[j].rect) + " is listed twice");
  std::vector<int> job_of_timing(timings.size());
  std::vector<char> timed(jobs.size(), 0);
  for (std::size_t t = 0; t < timings.size(); ++t) {
    const JobTiming& m = timings[t];
    const auto what = [&] { return "timing of " + job_text(m.brick, m.rect); };
    if (m.rank < 0 || m.rank >= ranks) fail(where, what() + ": rank " + range_text(m.rank, ranks));
    if (m.rect.empty()) fail(where, what() + ": empty rect");
    if (!finite_nonnegative(m.seconds))
      fail(where,
           what() + ": seconds " + std::to_string(m.seconds) + " is not a finite value >= 0");
    const auto it = job_of_key.find(key_of(m.brick, m.rect));
    if (it == job_of_key.end()) fail(where, what() + " matches no job that ran");
    if (timed[it->second]) fail(where, what() + " is given twice");
    timed[it->second] = 1;
    job_of_timing[t] = it->second;
  }
  for (std::size_t j = 0; j < jobs.size(); ++j)
    if (!timed[j]) fail(where, "job " + job_text(jobs[j].brick, jobs[j].rect) + " has no timing");
  return job_of_timing;
}

void validate_jobs(const std::vector<Job>& jobs, const BrickDistribution& d,
                   const std::vector<double>& speed, const char* where) {
  const std::size_t ranks = d.bricks_of_rank.size();
  if (speed.size() != ranks)
    fail(where, std::to_string(speed.size()) + " speeds for " + std::to_string(ranks) + " ranks");
  for (std::size_t r = 0; r < ranks; ++r)
    if (!(std::isfinite(speed[r]) && speed[r] > 0))
      fail(where, "rank " + std::to_string(r) + " has speed " + std::to_string(speed[r]) +
                      " (must be > 0)");
  for (const Job& j : jobs) {
    if (j.brick < 0 || j.brick >= int(d.ranks_of_brick.size()))
      fail(where, "job brick " + range_text(j.brick, d.ranks_of_brick.size()));
    if (d.ranks_of_brick[j.brick].empty())
      fail(where, "brick " + std::to_string(j.brick) + " is held by no rank");
    if (!finite_nonnegative(j.work))
      fail(where, "job " + job_text(j.brick, j.rect) + " has work " + std::to_string(j.work));
  }
}

// Best-fit decreasing order: work descending, then brick, rect y0, x0 ascending, then the
// job's index, so the order is total and the same with every standard library's sort.
std::vector<int> decreasing_work_order(const std::vector<Job>& jobs) {
  std::vector<int> order(jobs.size());
  std::iota(order.begin(), order.end(), 0);
  std::sort(order.begin(), order.end(), [&](int a, int b) {
    const Job &ja = jobs[a], &jb = jobs[b];
    return std::make_tuple(-ja.work, ja.brick, ja.rect.y0, ja.rect.x0, a) <
           std::make_tuple(-jb.work, jb.brick, jb.rect.y0, jb.rect.x0, b);
  });
  return order;
}

void split_into(const Job& job, double threshold, int min_side, std::vector<Job>& out) {
  const PixelRect& r = job.rect;
  const bool along_x = r.width() >= r.height();
  const int half = (along_x ? r.width() : r.height()) / 2;  // the first half; the second is >= it
  if (!(job.work > threshold) || half < min_side) {
    out.push_back(job);
    return;
  }
  PixelRect first = r, second = r;
  if (along_x)
    first.x1 = second.x0 = r.x0 + half;
  else
    first.y1 = second.y0 = r.y0 + half;
  // The second half gets the remainder so that the pieces' work sums to the job's.
  const double first_work = job.work * double(first.area()) / double(r.area());
  split_into({job.brick, first, first_work}, threshold, min_side, out);
  split_into({job.brick, second, job.work - first_work}, threshold, min_side, out);
}

// Maximum flow (Dinic's algorithm), for the minimum cuts of makespan_lower_bound.
class MaxFlow {
 public:
  explicit MaxFlow(int nodes) : adjacent_(nodes), level_(nodes), next_(nodes) {}
  void add_edge(int from, int to, double capacity) {
    adjacent_[from].push_back(int(edges_.size()));
    edges_.push_back({to, capacity});
    adjacent_[to].push_back(int(edges_.size()));
    edges_.push_back({from, 0.0});
    // Residues below this are roundoff of subtracting a flow from a capacity, not capacity:
    // treating them as open edges would only add ever smaller augmentations.
    tolerance_ = std::max(tolerance_, 1e-12 * capacity);
  }
  // Pushes a maximum flow from s to t; returns the source side of a minimum cut (per node,
  // whether the residual graph still reaches it from s).
  std::vector<char> min_cut_source_side(int s, int t) {
    while (level_from(s), level_[t] >= 0) {
      std::fill(next_.begin(), next_.end(), 0);
      while (push(s, t, std::numeric_limits<double>::infinity()) > 0) {
      }
    }
    std::vector<char> side(level_.size());
    for (std::size_t v = 0; v < level_.size(); ++v) side[v] = level_[v] >= 0;
    return side;
  }

 private:
  struct Edge {
    int to;
    double residual;  // edge i ^ 1 is the reverse of edge i
  };
  bool open(const Edge& e) const { return e.residual > tolerance_; }
  void level_from(int s) {
    std::fill(level_.begin(), level_.end(), -1);
    std::deque<int> queue{s};
    level_[s] = 0;
    while (!queue.empty()) {
      const int u = queue.front();
      queue.pop_front();
      for (int id : adjacent_[u])
        if (open(edges_[id]) && level_[edges_[id].to] < 0) {
          level_[edges_[id].to] = level_[u] + 1;
          queue.push_back(edges_[id].to);
        }
    }
  }
  double push(int u, int t, double limit) {
    if (u == t) return limit;
    for (; next_[u] < int(adjacent_[u].size()); ++next_[u]) {
      const int id = adjacent_[u][next_[u]];
      const Edge& e = edges_[id];
      if (!open(e) || level_[e.to] != level_[u] + 1) continue;
      const double f = push(e.to, t, std::min(limit, e.residual));
      if (f > 0) {
        edges_[id].residual -= f;
        edges_[id ^ 1].residual += f;
        return f;
      }
    }
    return 0;
  }

  std::vector<Edge> edges_;
  std::vector<std::vector<int>> adjacent_;
  std::vector<int> level_, next_;
  double tolerance_ = 0;
};

// The jobs of the bricks whose holders all lie in the rank set S must run on S, so their work
// over the speed of S bounds the makespan (Hall's condition); over all S the largest such ratio
// is the optimum of the schedule with jobs divisible at will.
double confined_ratio(const std::vector<double>& work_of_brick, const BrickDistribution& d,
                      const std::vector<double>& speed, const std::vector<char>& in_set) {
  double work = 0, speed_of_set = 0;
  for (std::size_t b = 0; b < work_of_brick.size(); ++b) {
    const std::vector<int>& holders = d.ranks_of_brick[b];
    if (work_of_brick[b] > 0 &&
        std::all_of(holders.begin(), holders.end(), [&](int r) { return in_set[r]; }))
      work += work_of_brick[b];
  }
  for (std::size_t r = 0; r < speed.size(); ++r)
    if (in_set[r]) speed_of_set += speed[r];
  return speed_of_set > 0 ? work / speed_of_set : 0.0;
}

// The rank set S maximizing W(S) - ratio * speed(S): a maximum-weight closure (taking a brick's
// work forces taking all its holders), the source side of a minimum cut between bricks (from the
// source, capacity their work) and ranks (to the sink, capacity ratio * speed), brick-to-holder
// edges with more capacity than all work together so that no minimum cut uses them.
std::vector<char> best_rank_set(const std::vector<double>& work_of_brick,
                                const BrickDistribution& d, const std::vector<double>& speed,
                                double ratio) {
  const int bricks = int(work_of_brick.size()), ranks = int(speed.size());
  const int source = 0, sink = 1, first_brick = 2, first_rank = 2 + bricks;
  const double unbounded = 2 * std::accumulate(work_of_brick.begin(), work_of_brick.end(), 0.0);
  MaxFlow g(2 + bricks + ranks);
  for (int b = 0; b < bricks; ++b) {
    if (work_of_brick[b] <= 0) continue;
    g.add_edge(source, first_brick + b, work_of_brick[b]);
    for (int r : d.ranks_of_brick[b]) g.add_edge(first_brick + b, first_rank + r, unbounded);
  }
  for (int r = 0; r < ranks; ++r) g.add_edge(first_rank + r, sink, ratio * speed[r]);
  const std::vector<char> side = g.min_cut_source_side(source, sink);
  return std::vector<char>(side.begin() + first_rank, side.end());
}

}  // namespace

// ------------------------------------------------------------------------------- cost model

CostModel::CostModel(int brick_count, int ranks) {
  require(brick_count > 0, "cost model", "no bricks");
  require(ranks > 0, "cost model", "no ranks");
  work_.assign(brick_count, -1.0);
  area_.assign(brick_count, 0.0);
  speed_.assign(ranks, 1.0);
  work_per_pixel_ = kFirstFrameWorkPerPixel;
}

double CostModel::predict(const BrickFootprint& f) const {
  if (f.brick < 0 || f.brick >= int(work_.size()))
    fail("cost model", "brick " + range_text(f.brick, work_.size()));
  if (f.rect.empty()) fail("cost model", "empty footprint of brick " + std::to_string(f.brick));
  const double area = double(f.rect.area());
  if (work_[f.brick] < 0) return area * work_per_pixel_;
  return work_[f.brick] * std::clamp(area / area_[f.brick], kMinAreaRatio, kMaxAreaRatio);
}

void CostModel::update(const std::vector<Job>& jobs_run, const std::vector<JobTiming>& timings) {
  for (const JobTiming& m : timings)
    if (m.brick < 0 || m.brick >= int(work_.size()))
      fail("cost model update", "timing brick " + range_text(m.brick, work_.size()));
  const std::vector<int> job_of_timing = match_timings(jobs_run, timings, int(speed_.size()));
  update_speeds(jobs_run, timings, job_of_timing);
  update_bricks(timings);
}

// A rank's new speed estimate is the work predicted for its jobs over the seconds it took. The
// predictions carry an unknown overall scale (the first frame's guess per pixel, or bricks last
// run on a rank whose speed was off), so the estimates are first scaled such that the measured
// seconds weighted with the old speeds would match the predicted total: an error common to all
// predictions then leaves the speeds alone, only the ranks' differences move them. Ranks with
// no jobs (or no predicted work, or no measured time) keep their speed.
void CostModel::update_speeds(const std::vector<Job>& jobs_run,
                              const std::vector<JobTiming>& timings,
                              const std::vector<int>& job_of_timing) {
  const std::size_t ranks = speed_.size();
  std::vector<double> predicted(ranks, 0.0), measured(ranks, 0.0);
  for (std::size_t t = 0; t < timings.size(); ++t) {
    predicted[timings[t].rank] += jobs_run[job_of_timing[t]].work;
    measured[timings[t].rank] += timings[t].seconds;
  }
  double predicted_total = 0, old_speed_seconds = 0;
  for (std::size_t r = 0; r < ranks; ++r)
    if (predicted[r] > 0 && measured[r] > 0) {
      predicted_total += predicted[r];
      old_speed_seconds += measured[r] * speed_[r];
    }
  if (predicted_total == 0) return;
  const double scale = old_speed_seconds / predicted_total;
  for (std::size_t r = 0; r < ranks; ++r)
    if (predicted[r] > 0 && measured[r] > 0)
      speed_[r] =
          (1 - kSpeedSmoothing) * speed_[r] + kSpeedSmoothing * scale * predicted[r] / measured[r];
  const double fastest = *std::max_element(speed_.begin(), speed_.end());
  for (double& s : speed_) s /= fastest;
}

// A brick's work is what its jobs took, each converted to speed-1 seconds with the (just
// updated) speed of the rank that ran it; its area is that of all its jobs, i.e. its footprint.
void CostModel::update_bricks(const std::vector<JobTiming>& timings) {
  std::map<int, std::pair<double, double>> measured;  // brick -> (work, area); ordered: determinism
  for (const JobTiming& m : timings) {
    auto& [work, area] = measured[m.brick];
    work += m.seconds * speed_[m.rank];
    area += double(m.rect.area());
  }
  for (const auto& [brick, wa] : measured) {
    work_[brick] = wa.first;
    area_[brick] = wa.second;
  }
  double work = 0, area = 0;
  for (std::size_t b = 0; b < work_.size(); ++b)
    if (work_[b] >= 0) {
      work += work_[b];
      area += area_[b];
    }
  if (area > 0) work_per_pixel_ = work / area;
}

const std::vector<double>& CostModel::speed() const { return speed_; }

// ---------------------------------------------------------------------------------- splitting

std::vector<Job> split_jobs(const std::vector<Job>& jobs, double threshold, int min_side) {
  require(threshold >= 0, "split jobs", "threshold " + std::to_string(threshold) + " is not >= 0");
  require(min_side >= 1, "split jobs", "min_side " + std::to_string(min_side) + " is not >= 1");
  std::vector<Job> out;
  for (const Job& j : jobs) {
    if (j.rect.empty()) fail("split jobs", "job " + job_text(j.brick, j.rect) + " is empty");
    if (!finite_nonnegative(j.work))
      fail("split jobs",
           "job " + job_text(j.brick, j.rect) + " has work " + std::to_string(j.work));
    split_into(j, threshold, min_side, out);
  }
  return out;
}

// Jobs of at most 1/(2R) of the total work leave the scheduler room: greedy list scheduling on
// R equal ranks finishes within (total / R) + (largest job) <= 1.5 x the mean load, and one
// brick that dominates the frame is spread over at least two ranks' worth of pieces. Smaller
// pieces would balance better but each is one more image layer to composite and one more
// per-job overhead; a piece of a split is about half of a job above the threshold, so splitting
// yields at most about 4R pieces.
double split_threshold(const std::vector<Job>& jobs, int ranks, double share) {
  require(ranks >= 1, "split threshold", "no ranks");
  require(share > 0 && share <= 1, "--split-share", "must lie in (0, 1]");
  double total = 0;
  for (const Job& j : jobs) total += j.work;
  return share * total / ranks;
}

// --------------------------------------------------------------------------------- scheduling

Schedule schedule_jobs(const std::vector<Job>& jobs, const BrickDistribution& d,
                       const std::vector<double>& speed) {
  validate_jobs(jobs, d, speed, "schedule jobs");
  Schedule s;
  s.rank_of_job.assign(jobs.size(), -1);
  s.predicted_seconds.assign(speed.size(), 0.0);
  for (int j : decreasing_work_order(jobs)) {
    int best = -1;
    double best_finish = 0;
    for (int r : d.ranks_of_brick[jobs[j].brick]) {
      const double finish = s.predicted_seconds[r] + jobs[j].work / speed[r];
      if (best < 0 || finish < best_finish) {
        best = r;
        best_finish = finish;
      }
    }
    s.rank_of_job[j] = best;
    s.predicted_seconds[best] = best_finish;
  }
  return s;
}

double makespan_lower_bound(const std::vector<Job>& jobs, const BrickDistribution& d,
                            const std::vector<double>& speed) {
  validate_jobs(jobs, d, speed, "makespan lower bound");
  double largest_job = 0;  // on its fastest holder
  std::vector<double> work_of_brick(d.ranks_of_brick.size(), 0.0);
  for (const Job& j : jobs) {
    double fastest = 0;
    for (int r : d.ranks_of_brick[j.brick]) fastest = std::max(fastest, speed[r]);
    largest_job = std::max(largest_job, j.work / fastest);
    work_of_brick[j.brick] += j.work;
  }
  // Dinkelbach's iteration for max_S W(S) / speed(S), starting from S = all ranks (the total
  // work on the total speed): each step's S maximizes W(S) - ratio * speed(S), which raises the
  // ratio until no set beats it. Each ratio is that of an actual set, so it is a valid bound
  // whatever the roundoff in the cut; the iteration cap only guards against endless ties.
  std::vector<char> all(speed.size(), 1);
  double ratio = confined_ratio(work_of_brick, d, speed, all);
  for (int step = 0; step < kMaxDinkelbachSteps && ratio > 0; ++step) {
    const double next =
        confined_ratio(work_of_brick, d, speed, best_rank_set(work_of_brick, d, speed, ratio));
    if (!(next > ratio)) break;
    ratio = next;
  }
  return std::max(largest_job, ratio);
}

}  // namespace hpv

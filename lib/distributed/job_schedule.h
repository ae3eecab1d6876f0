// Per-frame load balancing of the distributed renderer (dissertation Sec. 7.2.2). Each visible
// brick's screen footprint is a job; a cost model predicts its work from the last frame's
// timings, expensive jobs are split into pixel sub-rectangles (Strategy 16, Adaptive
// Granularity), and a best-fit decreasing heuristic assigns every job to one rank that holds
// its brick. Every rank runs these on the same inputs and gets the same schedule, so the
// schedule itself is never sent (Strategy 32); only the timings are broadcast.
#pragma once
#include <vector>

#include "distributed/brick_distribution.h"
#include "distributed/pixel_rect.h"

namespace hpv {

struct BrickFootprint {  // this frame's screen footprint of a brick (non-empty)
  int brick;
  PixelRect rect;
};
struct Job {  // predicted work in seconds on a speed-1 rank
  int brick;
  PixelRect rect;
  double work;
};
struct JobTiming {  // measured last frame
  int brick;
  PixelRect rect;
  int rank;
  double seconds;
};
struct Schedule {
  std::vector<int> rank_of_job;           // per job, in the order of the jobs given
  std::vector<double> predicted_seconds;  // per rank: sum of work / speed of its jobs
};

// Predicts each brick's work from what it cost last time, and each rank's relative speed.
// Holds the same state on every rank as long as every rank feeds it the same timings.
class CostModel {
 public:
  CostModel(int brick_count, int ranks);
  // Work predicted for a brick's footprint this frame: last frame's measured work of that brick
  // (sum over its jobs of seconds * speed of the rank that ran it), scaled by the ratio of this
  // footprint's area to last frame's footprint area of that brick (rays scale with area; the
  // ratio clamped to [0.25, 4]); a brick never measured: its area times the mean work per pixel
  // of the measured bricks, or its area times 1e-7 s when nothing was measured yet.
  double predict(const BrickFootprint& f) const;
  // After a frame: the jobs that ran (with the work predicted for them) and every rank's
  // timings of them (the same vector on every rank; matched to the jobs by brick and rect,
  // one timing per job). Updates the ranks' speeds first: half the old speed plus half the
  // predicted work of the rank's jobs over their measured seconds (rescaled so that an error
  // common to all predictions cancels), then normalized to fastest = 1; ranks without jobs keep
  // theirs. Then each measured brick's work, with the new speeds.
  void update(const std::vector<Job>& jobs_run, const std::vector<JobTiming>& timings);
  // Per rank, relative to the fastest rank (speed 1); all 1 before the first update.
  const std::vector<double>& speed() const;

 private:
  void update_speeds(const std::vector<Job>& jobs_run, const std::vector<JobTiming>& timings,
                     const std::vector<int>& job_of_timing);
  void update_bricks(const std::vector<JobTiming>& timings);

  std::vector<double> work_;   // per brick: measured work (speed-1 seconds), < 0: never measured
  std::vector<double> area_;   // per brick: pixel area of the footprint it was measured at
  std::vector<double> speed_;  // per rank
  double work_per_pixel_ = 0;  // over the measured bricks; 1e-7 s until one is
};

// Recursive splitting: a job whose predicted work exceeds `threshold` is cut in two along its
// longer pixel side (the halves' work proportional to their area), recursively, until under the
// threshold or a half would have a side below min_side pixels. The pieces of a job follow each
// other in the output, in the input's job order.
std::vector<Job> split_jobs(const std::vector<Job>& jobs, double threshold, int min_side = 8);

// The threshold the renderer uses: share * total predicted work / ranks, by default half a
// rank's fair share. Pieces that small keep greedy scheduling on equal ranks within 1.5x the
// mean load, while splitting adds only about 4 * ranks pieces (each one more image layer to
// composite); a smaller share trades compositing for balance (render --split-share).
double split_threshold(const std::vector<Job>& jobs, int ranks, double share = 0.5);

// Best-fit decreasing: jobs by predicted work descending (ties: lower brick, then rect y0, x0),
// each to the rank that holds its brick and whose predicted finishing time (load + work / speed)
// is least (ties: lowest rank). speed: per rank of d, > 0.
Schedule schedule_jobs(const std::vector<Job>& jobs, const BrickDistribution& d,
                       const std::vector<double>& speed);

// A lower bound on the optimal makespan (the largest predicted seconds of any rank): the larger
// of (1) the largest job on its fastest holder and (2) the largest over rank sets S of the work
// of the jobs whose bricks only ranks in S hold, over the speed of S. (2) includes all work on
// all speed, each holder set of a brick, and with redundancy 1 each rank's forced load; its
// maximum over all S (found with min cuts) is the optimum when jobs could be divided at will.
double makespan_lower_bound(const std::vector<Job>& jobs, const BrickDistribution& d,
                            const std::vector<double>& speed);

}  // namespace hpv

#include "distributed_render.h"

#include <mpi.h>
#include <omp.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <thread>

#include "core/error.h"
#include "core/version.h"
#include "distributed/brick_distribution.h"
#include "distributed/brick_gpu.h"
#include "distributed/brick_jobs.h"
#include "distributed/brick_render.h"
#include "distributed/footprint.h"
#include "distributed/job_schedule.h"
#include "distributed/visibility_order.h"
#include "distributed/mpi/collective.h"
#include "io/image_io.h"
#include "io/json_file.h"
#include "render/render.h"
#include "core/timing.h"

namespace hpv {

namespace {

using Clock = std::chrono::steady_clock;

// MPI for the duration of one run; MPI_Init_thread with FUNNELED because OpenMP threads run
// between the MPI calls, which only the main thread makes.
class MpiSession {
 public:
  MpiSession() {
    int init = 0;
    MPI_Initialized(&init);
    if (!init) {
      int provided = 0;
      MPI_Init_thread(nullptr, nullptr, MPI_THREAD_FUNNELED, &provided);
      owned_ = true;
    }
    MPI_Comm_rank(MPI_COMM_WORLD, &rank_);
    MPI_Comm_size(MPI_COMM_WORLD, &size_);
  }
  ~MpiSession() {
    if (owned_) MPI_Finalize();
  }
  int rank() const { return rank_; }
  int size() const { return size_; }

 private:
  bool owned_ = false;
  int rank_ = 0, size_ = 1;
};

std::string broadcast_string(const std::string& s, int root, MPI_Comm comm) {
  long long n = (long long)s.size();
  MPI_Bcast(&n, 1, MPI_LONG_LONG, root, comm);
  std::string out(std::size_t(n), '\0');
  int rank;
  MPI_Comm_rank(comm, &rank);
  if (rank == root) out = s;
  MPI_Bcast(out.data(), int(n), MPI_CHAR, root, comm);
  return out;
}

// Ranks on this host (they share its memory): for the default memory budget and the GPU.
int local_ranks(int* local_rank) {
  MPI_Comm node;
  MPI_Comm_split_type(MPI_COMM_WORLD, MPI_COMM_TYPE_SHARED, 0, MPI_INFO_NULL, &node);
  int n = 1;
  MPI_Comm_size(node, &n);
  MPI_Comm_rank(node, local_rank);
  MPI_Comm_free(&node);
  return n;
}

std::uint64_t available_memory_bytes() {
  std::ifstream in("/proc/meminfo");
  std::string key;
  std::uint64_t kib = 0;
  std::string unit;
  while (in >> key >> kib >> unit)
    if (key == "MemAvailable:") return kib * 1024;
  return std::uint64_t(1) << 32;
}

// Each rank's brick capacity under its budget; a rank that can hold no brick fails the run.
int brick_capacity(const BrickGrid& bg, DType t, std::uint64_t budget) {
  std::uint64_t largest = 0;
  for (int id = 0; id < bg.brick_count(); ++id) largest = std::max(largest, brick_bytes(bg, t, id));
  const std::uint64_t cap = budget / std::max<std::uint64_t>(largest, 1);
  if (cap == 0)
    throw InputError("--brick-memory: " + std::to_string(budget) + " bytes hold no brick (the largest of the " +
                     std::to_string(bg.brick_count()) + " bricks takes " + std::to_string(largest) +
                     " bytes): give more memory or more bricks");
  return int(std::min<std::uint64_t>(cap, std::uint64_t(bg.brick_count())));
}

// The options that every rank must share for the schedules to agree (the memory budget and the
// simulated speed may differ per rank).
std::string shared_signature(const DistributedOptions& o) {
  nlohmann::json j = o.parameters;
  j.erase("brick_memory");
  j["input"] = o.input;
  return j.dump();
}

struct FrameStats {
  int jobs = 0, split_jobs = 0, visible_bricks = 0;
  std::vector<double> rank_seconds, predicted_seconds;
  double schedule_seconds = 0, composite_seconds = 0, frame_seconds = 0, predicted_total = 0, measured_total = 0;
  std::uint64_t samples = 0;
};

nlohmann::json to_json(const FrameStats& f, int index) {
  const auto [mn, mx] = std::minmax_element(f.rank_seconds.begin(), f.rank_seconds.end());
  return {{"frame", index},
          {"jobs", f.jobs},
          {"split_jobs", f.split_jobs},
          {"visible_bricks", f.visible_bricks},
          {"rank_seconds", f.rank_seconds},
          {"predicted_seconds", f.predicted_seconds},
          {"max_rank_seconds", *mx},
          {"min_rank_seconds", *mn},
          {"max_over_min", *mn > 0 ? *mx / *mn : 0.0},
          {"predicted_total_seconds", f.predicted_total},
          {"measured_total_seconds", f.measured_total},
          {"schedule_seconds", f.schedule_seconds},
          {"composite_seconds", f.composite_seconds},
          {"frame_seconds", f.frame_seconds},
          {"samples", f.samples}};
}

// Rows [strip_begin(r), strip_begin(r + 1)) of the image are composited by rank r.
int strip_begin(int r, int ranks, int height) { return int(std::int64_t(r) * height / ranks); }

// Direct send: every rank sends each of its fragments, cropped, to the ranks whose strips it
// covers, and composites its own strip from what it receives; rank 0 gathers the strips.
// (Binary swap needs one image per rank that lies wholly in front of or behind another rank's;
// here a rank renders bricks scattered through the volume, so no such order of ranks exists,
// while the bricks themselves have one front-to-back order for every pixel: visibility_order.h.)
Image composite_direct_send(const std::vector<Fragment>& mine, const std::vector<int>& order, int width, int height,
                            Vec3f background, int rank, int ranks) {
  if (ranks == 1) {  // nothing to send
    Image full(width, height);
    composite_fragments(mine, order, PixelRect{0, 0, width, height}, background, &full);
    return full;
  }
  std::vector<std::vector<char>> out(ranks);
  for (const Fragment& f : mine) {
    // Only the pixels with opacity travel: a footprint is a bounding rectangle, and behind the
    // eye plane it is the whole image.
    const PixelRect covered = covered_rect(f);
    for (int r = 0; r < ranks; ++r) {
      const PixelRect strip{0, strip_begin(r, ranks, height), width, strip_begin(r + 1, ranks, height)};
      const Fragment c = crop(f, intersect(covered, strip));
      if (!c.rect.empty()) append_fragment(c, &out[r]);
    }
  }
  std::vector<int> send_counts(ranks), recv_counts(ranks), sdispl(ranks), rdispl(ranks);
  std::vector<char> send;
  for (int r = 0; r < ranks; ++r) {
    if (out[r].size() > std::size_t(INT32_MAX) || send.size() + out[r].size() > std::size_t(INT32_MAX))
      throw Error("compositing: more than 2 GiB of fragments per rank; use more ranks or a smaller image");
    sdispl[r] = int(send.size());
    send_counts[r] = int(out[r].size());
    send.insert(send.end(), out[r].begin(), out[r].end());
  }
  MPI_Alltoall(send_counts.data(), 1, MPI_INT, recv_counts.data(), 1, MPI_INT, MPI_COMM_WORLD);
  std::int64_t total = 0;
  for (int r = 0; r < ranks; ++r) {
    rdispl[r] = int(total);
    total += recv_counts[r];
  }
  if (total > INT32_MAX) throw Error("compositing: more than 2 GiB of fragments for one strip");
  std::vector<char> recv(static_cast<std::size_t>(total));
  MPI_Alltoallv(send.data(), send_counts.data(), sdispl.data(), MPI_CHAR, recv.data(), recv_counts.data(),
                rdispl.data(), MPI_CHAR, MPI_COMM_WORLD);
  const std::vector<Fragment> frags = read_fragments(recv.data(), recv.size());
  const PixelRect strip{0, strip_begin(rank, ranks, height), width, strip_begin(rank + 1, ranks, height)};
  Image strip_img(width, height);
  composite_fragments(frags, order, strip, background, &strip_img);
  // Gather the strips' rows on rank 0.
  std::vector<int> counts(ranks), displs(ranks);
  for (int r = 0; r < ranks; ++r) {
    displs[r] = strip_begin(r, ranks, height) * width * 4;
    counts[r] = (strip_begin(r + 1, ranks, height) - strip_begin(r, ranks, height)) * width * 4;
  }
  Image full(rank == 0 ? width : 0, rank == 0 ? height : 0);
  MPI_Gatherv(strip_img.rgba.data() + displs[rank], counts[rank], MPI_FLOAT, full.rgba.data(), counts.data(),
              displs.data(), MPI_FLOAT, 0, MPI_COMM_WORLD);
  return full;
}

}  // namespace

int default_brick_count(int ranks) {
  int k = 2;
  while (k * k * k < 4 * ranks) ++k;
  return k * k * k;
}

std::string frame_path(const std::string& pattern, int index, int frames) {
  const std::size_t at = pattern.find('%');
  if (at == std::string::npos) {
    if (frames > 1)
      throw InputError("-o: " + pattern + " names one file for " + std::to_string(frames) +
                       " frames; put %d or %04d where the frame number goes");
    return pattern;
  }
  std::size_t end = at + 1;
  int width = 0;
  bool zero = false;
  if (end < pattern.size() && pattern[end] == '0') {
    zero = true;
    ++end;
  }
  while (end < pattern.size() && std::isdigit((unsigned char)pattern[end]) && width < 100) width = width * 10 + (pattern[end++] - '0');
  if (end >= pattern.size() || pattern[end] != 'd')
    throw InputError("-o: " + pattern + ": the frame number must be written %d or %0Nd");
  std::string num = std::to_string(index);
  if (int(num.size()) < width) num.insert(0, std::size_t(width - int(num.size())), zero ? '0' : ' ');
  return pattern.substr(0, at) + num + pattern.substr(end + 1);
}

int render_distributed(const DistributedOptions& o) {
  MpiSession mpi;
  const int rank = mpi.rank(), ranks = mpi.size();
  const bool talk = rank == 0 && !o.quiet;
  auto t_start = Clock::now();

  collective(MPI_COMM_WORLD, "options", [&] {
    validate_render_options(o.render);
    require(o.split_share > 0 && o.split_share <= 1, "--split-share", "must lie in (0, 1]");
    if (!o.speed.empty() && int(o.speed.size()) != ranks)
      throw InputError("--simulate-speed: " + std::to_string(o.speed.size()) + " speeds for " + std::to_string(ranks) + " ranks");
    for (double s : o.speed)
      require(std::isfinite(s) && s > 0 && s <= 1, "--simulate-speed", "speeds must lie in (0, 1]");
    if (broadcast_string(shared_signature(o), 0, MPI_COMM_WORLD) != shared_signature(o))
      throw InputError("the options differ from rank 0's (every rank must render the same volume with the same parameters)");
  });

  // Every rank reads the volume (as on a cluster, from a shared file system); a rank that
  // cannot fails the run with its message on rank 0.
  AnyVolume vol;
  VolumeMapping mapping;
  collective(MPI_COMM_WORLD, "reading the volume", [&] {
    vol = load_volume(o.input, o.reader);
    mapping = mapping_of(vol);
  });
  collective(MPI_COMM_WORLD, "the volume", [&] {
    const std::string sig = nlohmann::json{{"dims", mapping.grid.dims}, {"dtype", dtype_name(mapping.dtype)},
                                           {"range", {mapping.min_value, mapping.max_value}}}.dump();
    if (broadcast_string(sig, 0, MPI_COMM_WORLD) != sig)
      throw InputError(o.input + ": this rank read a different volume than rank 0 (" + sig + ")");
  });

  int local_rank = 0;
  const int on_host = local_ranks(&local_rank);
  RenderOptions ro = o.render;
  if (ro.threads == 0) ro.threads = std::max(1, int(std::thread::hardware_concurrency()) / on_host);
  omp_set_num_threads(ro.threads);

  // Bricks, capacities and the distribution (Sec. 7.2.1), computed alike on every rank.
  BrickGrid bg;
  int capacity = 0;
  collective(MPI_COMM_WORLD, "bricks", [&] {
    bg = make_brick_grid(mapping.grid, o.bricks > 0 ? o.bricks : default_brick_count(ranks), ghost_for(ro));
    const std::uint64_t budget = o.brick_memory ? o.brick_memory : available_memory_bytes() / 2 / std::uint64_t(on_host);
    capacity = brick_capacity(bg, mapping.dtype, budget);
  });
  std::vector<int> capacities(ranks);
  MPI_Allgather(&capacity, 1, MPI_INT, capacities.data(), 1, MPI_INT, MPI_COMM_WORLD);
  BrickDistribution dist;
  collective(MPI_COMM_WORLD, "distributing the bricks", [&] {
    DistributionParams dp;
    dp.capacity = capacities;
    dp.redundancy = o.redundancy;
    dp.clustered = o.clustered;
    dp.seed = o.seed;
    dist = distribute_bricks(bg.centers_in_bricks(), dp);
  });

  std::map<int, AnyBrick> held;
  std::vector<char> visible(std::size_t(bg.brick_count()), 0);
  collective(MPI_COMM_WORLD, "extracting the bricks", [&] {
    for (int id : dist.bricks_of_rank[rank]) {
      held.emplace(id, extract_brick(vol, bg, id));
      visible[id] = brick_contributes(held.at(id), mapping, o.tf);
    }
    vol = AnyVolume();  // only the bricks stay
  });
  // A brick that no opacity of the TF reaches needs no job on any rank (skipping).
  MPI_Allreduce(MPI_IN_PLACE, visible.data(), bg.brick_count(), MPI_CHAR, MPI_MAX, MPI_COMM_WORLD);

  // One rank per GPU: the ranks of a host take the host's GPUs in turn.
  std::unique_ptr<GpuBrickRenderer> gpu;
  std::string device = "cpu (" + std::to_string(ro.threads) + " threads)";
  collective(MPI_COMM_WORLD, "setting up the devices", [&] {
    const bool use_gpu = ro.device == Device::Cuda || (ro.device == Device::Auto && gpu_available());
    if (!use_gpu) return;
    gpu = std::make_unique<GpuBrickRenderer>(held, mapping, o.tf, ro, local_rank);
    device = gpu->device_name();
  });
  // This rank's jobs of a frame (indices into jobs): their fragments, and each job's seconds.
  auto render_mine = [&](const std::vector<Job>& jobs, const std::vector<std::size_t>& mine, const Camera& cam,
                         std::vector<double>* seconds, JobStats* js) {
    std::vector<Fragment> frags;
    if (gpu) {
      for (std::size_t j : mine) {
        auto t = Clock::now();
        frags.push_back(gpu->render(jobs[j].brick, bg, cam, jobs[j].rect, js));
        (*seconds)[j] = seconds_since(t);
      }
      return frags;
    }
    std::vector<BrickJob> req;
    for (std::size_t j : mine) req.push_back({&held.at(jobs[j].brick), jobs[j].rect});
    std::vector<double> s;
    frags = render_bricks_cpu(req, bg, mapping, o.tf, cam, ro, &s, js);
    for (std::size_t k = 0; k < mine.size(); ++k) (*seconds)[mine[k]] = s[k];
    return frags;
  };

  std::vector<Camera> cams;
  collective(MPI_COMM_WORLD, "cameras", [&] {
    cams = o.cameras(mapping.grid);
    if (cams.empty()) throw InputError("no frames to render");
    for (const Camera& c : cams) c.validate("camera");
    frame_path(o.output, 0, int(cams.size()));
    if (rank == 0) {
      const std::filesystem::path dir = std::filesystem::path(o.output).parent_path();
      if (!dir.empty()) std::filesystem::create_directories(dir);
    }
  });

  CostModel model(bg.brick_count(), ranks);
  std::vector<nlohmann::json> frames_json;
  const double my_speed = o.speed.empty() ? 1.0 : o.speed[rank];
  for (std::size_t fi = 0; fi < cams.size(); ++fi) {
    const Camera& cam = cams[fi];
    FrameStats fs;
    auto t_frame = Clock::now();
    // Jobs and schedule (Sec. 7.2.2): the same on every rank, from the same timings.
    auto t_sched = Clock::now();
    std::vector<Job> jobs = frame_jobs(bg, visible, cam, model);
    fs.visible_bricks = int(jobs.size());
    if (o.split && ranks > 1) jobs = split_jobs(jobs, split_threshold(jobs, ranks, o.split_share));
    const Schedule sched = schedule_jobs(jobs, dist, model.speed());
    fs.schedule_seconds = seconds_since(t_sched);
    fs.jobs = int(jobs.size());
    fs.split_jobs = fs.jobs - fs.visible_bricks;
    fs.predicted_seconds = sched.predicted_seconds;
    for (const Job& j : jobs) fs.predicted_total += j.work;

    std::vector<Fragment> mine;
    std::vector<double> job_seconds(jobs.size(), 0.0);
    std::uint64_t samples = 0;
    collective(MPI_COMM_WORLD, "rendering frame " + std::to_string(fi), [&] {
      std::vector<std::size_t> my_jobs;
      for (std::size_t j = 0; j < jobs.size(); ++j)
        if (sched.rank_of_job[j] == rank) my_jobs.push_back(j);
      auto t = Clock::now();
      JobStats js;
      mine = render_mine(jobs, my_jobs, cam, &job_seconds, &js);
      // A simulated slower device: wait out the difference (and leave the cores to others), and
      // let every job take 1/speed as long.
      if (my_speed < 1) {
        std::this_thread::sleep_for(std::chrono::duration<double>(seconds_since(t) * (1 / my_speed - 1)));
        for (std::size_t j : my_jobs) job_seconds[j] /= my_speed;
      }
      samples = js.samples;
    });
    // Every rank gets every job's time (each job has one renderer; the others add zero).
    MPI_Allreduce(MPI_IN_PLACE, job_seconds.data(), int(job_seconds.size()), MPI_DOUBLE, MPI_SUM, MPI_COMM_WORLD);
    MPI_Allreduce(&samples, &fs.samples, 1, MPI_UINT64_T, MPI_SUM, MPI_COMM_WORLD);
    fs.rank_seconds.assign(ranks, 0.0);
    std::vector<JobTiming> timings;
    for (std::size_t j = 0; j < jobs.size(); ++j) {
      fs.rank_seconds[sched.rank_of_job[j]] += job_seconds[j];
      fs.measured_total += job_seconds[j];
      timings.push_back({jobs[j].brick, jobs[j].rect, sched.rank_of_job[j], job_seconds[j]});
    }
    model.update(jobs, timings);

    // Compositing is timed from the moment the last rank finished rendering, so that it does not
    // include waiting for that rank (which rank_seconds already shows).
    MPI_Barrier(MPI_COMM_WORLD);
    auto t_comp = Clock::now();
    Image img;
    collective(MPI_COMM_WORLD, "compositing frame " + std::to_string(fi),
               [&] {
      img = composite_direct_send(mine, brick_visibility_order(bg, cam), cam.width, cam.height, ro.background, rank, ranks);
    });
    double comp = seconds_since(t_comp);
    MPI_Allreduce(MPI_IN_PLACE, &comp, 1, MPI_DOUBLE, MPI_MAX, MPI_COMM_WORLD);
    fs.composite_seconds = comp;
    collective(MPI_COMM_WORLD, "writing frame " + std::to_string(fi), [&] {
      if (rank == 0) write_image(img, frame_path(o.output, int(fi), int(cams.size())));
    });
    fs.frame_seconds = seconds_since(t_frame);
    if (rank == 0) frames_json.push_back(to_json(fs, int(fi)));
    if (talk) {
      const auto [mn, mx] = std::minmax_element(fs.rank_seconds.begin(), fs.rank_seconds.end());
      std::fprintf(stderr, "render: frame %zu/%zu: %d jobs, rank time %.3f-%.3f s, composite %.3f s\n", fi + 1,
                   cams.size(), fs.jobs, *mn, *mx, fs.composite_seconds);
    }
  }

  const std::vector<std::string> devices = gather_strings(MPI_COMM_WORLD, device);
  std::uint64_t rss = o.peak_rss ? o.peak_rss() : 0;
  std::vector<std::uint64_t> rss_all(ranks);
  MPI_Gather(&rss, 1, MPI_UINT64_T, rss_all.data(), 1, MPI_UINT64_T, 0, MPI_COMM_WORLD);
  collective(MPI_COMM_WORLD, "writing the statistics", [&] {
    if (rank != 0 || o.stats_path.empty()) return;
    std::vector<double> quality;
    for (int r = 0; r < ranks; ++r) quality.push_back(distribution_quality(bg.centers_in_bricks(), dist.bricks_of_rank[r]));
    nlohmann::json j = {{"tool", "render"},
                        {"hpvkit_version", version()},
                        {"mode", "distributed"},
                        {"input", o.input},
                        {"output", o.output},
                        {"parameters", o.parameters},
                        {"ranks", ranks},
                        {"threads_per_rank", ro.threads},
                        {"devices", devices},
                        {"bricks", {{"count", bg.brick_count()}, {"grid", bg.count}, {"ghost", bg.ghost}}},
                        {"capacity", capacities},
                        {"bricks_of_rank", dist.bricks_of_rank},
                        {"redundancy", distribution_redundancy(dist, bg.brick_count())},
                        {"distribution_quality", quality},
                        {"distribution_swaps", dist.swaps},
                        {"visible_bricks", std::count(visible.begin(), visible.end(), 1)},
                        {"frames", frames_json},
                        {"peak_rss_bytes", rss_all},
                        {"seconds_total", seconds_since(t_start)}};
    write_json_file(o.stats_path, j);
  });
  return 0;
}

}  // namespace hpv

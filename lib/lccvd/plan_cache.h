// Task plans of clean groups, kept per displacement direction, for the slot exchange's host
// plan (exchange_slots.cpp). Late in a run almost every pair of a group is stable, yet planning
// a group costs the same: the pair sweep, the swap network and a record lookup per pair (1.7 ms
// per iteration for 24576 sites on 16 threads of the GPU host). A group's plan depends only on
// its sites' positions, radii, counts and stability records; positions, counts and records
// change only with a site's version, radii also without it (a pair that exchanges nothing
// still tightens its sites' radii). So when a group of direction d has the same sites at the
// same versions and radii as when it was last planned, and that plan's items all came back
// stable or unchanged (their records then match the versions), planning it again would find
// every candidate pair surely stable: no items, the same counts. Such a group is not planned
// again; the result is the one a fresh plan gives, bit for bit (test
// LccvdSlots.KeptCleanPlansChangeNothing).
#pragma once
#include <cstdint>
#include <vector>

namespace hpv::lccvd {

class GroupPlanCache {
 public:
  explicit GroupPlanCache(int directions) : by_dir_(std::size_t(directions)) {}

  // Makes room for `groups` groups of direction dir (before the groups are planned in parallel).
  void prepare(int dir, std::size_t groups) {
    auto& v = by_dir_[std::size_t(dir)];
    if (v.size() != groups) v.assign(groups, Entry());
  }

  // Whether group k of direction dir (its sites in index order) is the clean group planned
  // last time, at the current versions; then *candidates and *pruned are that plan's counts.
  bool clean(int dir, std::size_t k, const std::vector<std::uint32_t>& sites, const std::vector<std::uint32_t>& version,
             const std::vector<double>& radius, std::uint64_t* candidates, std::uint64_t* pruned) const {
    const Entry& e = by_dir_[std::size_t(dir)][k];
    if (!e.clean || e.sites != sites) return false;
    for (std::size_t a = 0; a < sites.size(); ++a)
      if (e.versions[a] != version[sites[a]] || e.radii[a] != radius[sites[a]]) return false;
    *candidates = e.candidates;
    *pruned = e.pruned;
    return true;
  }

  // Group k of direction dir was planned: its sites, their versions, the candidate pairs (all
  // would be surely stable next time if clean) and the pairs the bounding spheres pruned.
  // Clean until mark_dirty.
  void remember(int dir, std::size_t k, const std::vector<std::uint32_t>& sites,
                const std::vector<std::uint32_t>& version, const std::vector<double>& radius,
                std::uint64_t candidates, std::uint64_t pruned) {
    Entry& e = by_dir_[std::size_t(dir)][k];
    e.sites = sites;
    e.versions.resize(sites.size());
    e.radii.resize(sites.size());
    for (std::size_t a = 0; a < sites.size(); ++a) {
      e.versions[a] = version[sites[a]];
      e.radii[a] = radius[sites[a]];
    }
    e.candidates = candidates;
    e.pruned = pruned;
    e.clean = true;
  }

  // An item of group k's plan was pruned on the device or changed points: its pairs may not
  // all be surely stable next time.
  void mark_dirty(int dir, std::size_t k) { by_dir_[std::size_t(dir)][k].clean = false; }

 private:
  struct Entry {
    std::vector<std::uint32_t> sites, versions;
    std::vector<double> radii;
    std::uint64_t candidates = 0, pruned = 0;
    bool clean = false;
  };
  std::vector<std::vector<Entry>> by_dir_;
};

}  // namespace hpv::lccvd

// A frame's render jobs: one per brick that the TF does not make wholly transparent and whose
// footprint the camera sees, with the cost the model predicts for it.
#pragma once
#include <vector>

#include "core/camera.h"
#include "core/transfer_function.h"
#include "distributed/brick_grid.h"
#include "distributed/brick_volume.h"
#include "distributed/job_schedule.h"

namespace hpv {

// False if no stored value of the brick (ghost layer included, which bounds every sample it
// owns) has a non-zero opacity in the TF: its fragments would be empty.
bool brick_contributes(const AnyBrick& b, const VolumeMapping& m, const TransferFunction& tf);

// Jobs in brick order, for the bricks with visible[id] != 0 and a non-empty footprint.
std::vector<Job> frame_jobs(const BrickGrid& bg, const std::vector<char>& visible, const Camera& cam,
                            const CostModel& model);

}  // namespace hpv

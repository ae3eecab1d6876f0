// OpenVDB volumes. Reading densifies the active-voxel bounding box of one float grid; voxels
// inside it that are not active take the tree's value there (the background, or the inside
// value of a level set's interior tiles), so level sets stay signed distances. Writing makes a
// float grid "density" of physical values with every voxel of the box active, so that reading
// it back gives the same box, spacing, origin and values.
//
// Index/world convention: OpenVDB centres voxel (i,j,k) at indexToWorld(i,j,k); ours centres it
// at origin + (i+0.5)*spacing. So origin = indexToWorld(bbox min) - spacing/2.
#include <openvdb/openvdb.h>
#include <openvdb/tools/Dense.h>

#include <cmath>
#include <mutex>

#include "core/error.h"
#include "io/atomic_file.h"
#include "io/raw_reader.h"
#include "io/volume_io.h"

namespace hpv {
namespace {

// The writer also stores the exact spacing and origin: OpenVDB re-derives the transform
// through a 4x4 matrix, and origin + s/2 - s/2 need not round back to origin, so reading
// them off the transform alone can be off by an ulp.
constexpr const char* kOriginMeta = "hpvkit_origin";
constexpr const char* kSpacingMeta = "hpvkit_spacing";

void init_openvdb() {
  static std::once_flag once;
  std::call_once(once, [] { openvdb::initialize(); });
}

std::string grid_list(const openvdb::GridPtrVec& grids) {
  std::string s;
  for (const auto& g : grids) s += (s.empty() ? "" : ", ") + g->getName() + " (" + g->valueType() + ")";
  return s.empty() ? "none" : s;
}

// --grid NAME, else the first float grid in file order.
std::string pick_grid(const openvdb::GridPtrVec& grids, const std::string& want, const std::string& path) {
  for (const auto& g : grids) {
    if (!want.empty() && g->getName() != want) continue;
    if (g->isType<openvdb::FloatGrid>()) return g->getName();
    require(want.empty(), path, "grid '" + want + "' holds " + g->valueType() + " values; only float grids can be read");
  }
  require(want.empty(), path, "no grid named '" + want + "' (grids: " + grid_list(grids) + ")");
  throw InputError(path + ": no float grid in the file (grids: " + grid_list(grids) + ")");
}

Vec3d to_vec(const openvdb::Vec3d& v) { return {v.x(), v.y(), v.z()}; }

Grid grid_geometry(const openvdb::FloatGrid& grid, const openvdb::CoordBBox& box, const std::string& where) {
  const openvdb::math::Transform& xf = grid.transform();
  require(xf.isLinear(), where, "has a non-linear (frustum) transform; only linear transforms are supported");
  Grid g;
  const openvdb::Coord dim = box.dim();
  g.dims = {dim.x(), dim.y(), dim.z()};
  // A rotated or sheared transform is treated as axis-aligned: spacing = the axes' lengths.
  g.spacing = to_vec(xf.voxelSize());
  g.origin = to_vec(xf.indexToWorld(box.min())) - 0.5 * g.spacing;
  auto origin = grid.getMetadata<openvdb::Vec3DMetadata>(kOriginMeta);
  auto spacing = grid.getMetadata<openvdb::Vec3DMetadata>(kSpacingMeta);
  if (origin && spacing && box.min() == openvdb::Coord(0, 0, 0)) {
    const Vec3d o = to_vec(origin->value()), s = to_vec(spacing->value());
    bool agrees = true;
    for (int a = 0; a < 3; ++a)
      agrees = agrees && std::abs(s[a] - g.spacing[a]) <= 1e-9 * s[a] && std::abs(o[a] - g.origin[a]) <= 1e-6 * s[a];
    if (agrees) {  // else the grid was edited since it was written: trust the transform
      g.origin = o;
      g.spacing = s;
    }
  }
  return g;
}

AnyVolume densify(const openvdb::FloatGrid& grid, const std::string& path) {
  const std::string where = path + ": grid '" + grid.getName() + "'";
  const openvdb::CoordBBox box = grid.evalActiveVoxelBoundingBox();
  require(!box.empty(), where, "has no active voxels");
  Volume<float> v;
  v.grid = grid_geometry(grid, box, where);
  v.grid.validate(where);
  rawio::check_allocation(v.grid.voxel_count() * sizeof(float), where);
  v.data.resize(v.grid.voxel_count());
  // LayoutXYZ: x fastest, our memory order.
  openvdb::tools::Dense<float, openvdb::tools::LayoutXYZ> dense(box, v.data.data());
  openvdb::tools::copyToDense(grid, dense);
  return v;
}

}  // namespace

AnyVolume read_vdb(const std::string& path, const std::string& grid_name) {
  init_openvdb();
  try {
    openvdb::io::File file(path);
    file.open(/*delayLoad=*/false);  // read everything now so that errors surface here
    std::string name = pick_grid(*file.readAllGridMetadata(), grid_name, path);
    auto grid = openvdb::gridPtrCast<openvdb::FloatGrid>(file.readGrid(name));
    file.close();
    require(grid != nullptr, path, "grid '" + name + "' is not a float grid");
    return densify(*grid, path);
  } catch (const hpv::Error&) {
    throw;
  } catch (const std::bad_alloc&) {
    throw;
  } catch (const std::exception& e) {  // openvdb::Exception and stream errors of a damaged file
    throw InputError(path + ": cannot read as an OpenVDB file (" + e.what() + ")");
  }
}

void write_vdb(const AnyVolume& any, const std::string& path, const ArtifactInfo& info) {
  init_openvdb();
  const Grid& g = grid_of(any);
  std::vector<float> physical(g.voxel_count());
  std::visit([&](const auto& v) {
    for (std::size_t i = 0; i < physical.size(); ++i) physical[i] = float(v.physical(v.data[i]));
  }, any);
  const openvdb::CoordBBox box(openvdb::Coord(0, 0, 0), openvdb::Coord(g.dims[0] - 1, g.dims[1] - 1, g.dims[2] - 1));
  try {
    auto grid = openvdb::FloatGrid::create(0.0f);
    openvdb::tools::Dense<float, openvdb::tools::LayoutXYZ> dense(box, physical.data());
    openvdb::tools::copyFromDense(dense, *grid, 0.0f);  // voxels equal to the background stay off
    // ...so switch the whole box on (values unchanged): the round trip then keeps the box.
    openvdb::BoolTree mask(false);
    mask.sparseFill(box, true, true);
    grid->tree().topologyUnion(mask);
    const openvdb::Vec3d s(g.spacing.x, g.spacing.y, g.spacing.z), o(g.origin.x, g.origin.y, g.origin.z);
    openvdb::math::MapBase::Ptr map(new openvdb::math::ScaleTranslateMap(s, o + 0.5 * s));
    grid->setTransform(openvdb::math::Transform::Ptr(new openvdb::math::Transform(map)));
    grid->setName("density");
    grid->insertMeta(kOriginMeta, openvdb::Vec3DMetadata(o));
    grid->insertMeta(kSpacingMeta, openvdb::Vec3DMetadata(s));

    openvdb::MetaMap meta;
    meta.insertMeta("hpvkit_format", openvdb::StringMetadata(kVolumeFormat));
    meta.insertMeta("hpvkit_version", openvdb::StringMetadata(HPV_VERSION));
    meta.insertMeta("tool", openvdb::StringMetadata(info.tool));
    meta.insertMeta("parameters", openvdb::StringMetadata(info.parameters.dump()));
    meta.insertMeta("inputs", openvdb::StringMetadata(nlohmann::json(info.inputs).dump()));
    meta.insertMeta("created_utc", openvdb::StringMetadata(utc_timestamp()));

    AtomicPath ap(path);
    openvdb::io::File file(ap.temp());
    file.write(openvdb::GridCPtrVec{grid}, meta);
    file.close();
    ap.commit();
  } catch (const hpv::Error&) {
    throw;
  } catch (const std::bad_alloc&) {
    throw;
  } catch (const std::exception& e) {
    throw Error(path + ": cannot write OpenVDB file (" + e.what() + ")");
  }
}

}  // namespace hpv

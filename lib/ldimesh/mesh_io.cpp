#include "ldimesh/mesh_io.h"

#include <algorithm>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <sstream>
#include <vector>

#include "core/error.h"
#include "io/atomic_file.h"

namespace hpv::ldi {

namespace {

constexpr std::size_t kWriteBlock = std::size_t(1) << 20;

void write_ply(const Mesh& m, std::ostream& os, const MeshWriteOptions& o) {
  os << "ply\nformat " << (o.ascii ? "ascii" : "binary_little_endian") << " 1.0\n";
  for (const auto& c : o.comments) os << "comment " << c << "\n";
  os << "element vertex " << m.vertices.size() << "\nproperty double x\nproperty double y\nproperty double z\n";
  os << "element face " << m.faces.size() << "\nproperty list uchar int vertex_indices\nend_header\n";
  if (o.ascii) {
    os.precision(17);
    for (const auto& v : m.vertices) os << v.x << ' ' << v.y << ' ' << v.z << '\n';
    for (const auto& f : m.faces) {
      os << corners(f);
      for (int c = 0; c < corners(f); ++c) os << ' ' << f[c];
      os << '\n';
    }
    return;
  }
  // x86-64 and aarch64 Linux are little-endian, the PLY byte order we declare. The records go
  // out in blocks of about 1 MiB: millions of small stream writes cost more than the bytes.
  std::vector<char> buf;
  buf.reserve(kWriteBlock + 64);
  auto flush_if_full = [&](bool force) {
    if (buf.size() >= kWriteBlock || (force && !buf.empty())) {
      os.write(buf.data(), std::streamsize(buf.size()));
      buf.clear();
    }
  };
  auto put = [&](const void* p, std::size_t n) {
    const char* c = static_cast<const char*>(p);
    buf.insert(buf.end(), c, c + n);
  };
  for (const auto& v : m.vertices) {
    const double xyz[3] = {v.x, v.y, v.z};
    put(xyz, sizeof xyz);
    flush_if_full(false);
  }
  for (const auto& f : m.faces) {
    const unsigned char n = static_cast<unsigned char>(corners(f));
    put(&n, 1);
    const std::int32_t idx[4] = {f[0], f[1], f[2], f[3]};
    put(idx, 4 * std::size_t(n));
    flush_if_full(false);
  }
  flush_if_full(true);
}

void write_obj(const Mesh& m, std::ostream& os, const MeshWriteOptions& o) {
  for (const auto& c : o.comments) os << "# " << c << "\n";
  os.precision(17);
  for (const auto& v : m.vertices) os << "v " << v.x << ' ' << v.y << ' ' << v.z << '\n';
  for (const auto& f : m.faces) {
    os << 'f';
    for (int c = 0; c < corners(f); ++c) os << ' ' << f[c] + 1;
    os << '\n';
  }
}

void add_polygon(Mesh& m, const std::vector<long>& idx, const std::string& where) {
  require(idx.size() >= 3, where, "a face with fewer than 3 vertices");
  for (long i : idx) require(i >= 0 && i < long(m.vertices.size()), where, "face index out of range");
  if (idx.size() == 4) {
    m.faces.push_back({int(idx[0]), int(idx[1]), int(idx[2]), int(idx[3])});
    return;
  }
  for (std::size_t k = 1; k + 1 < idx.size(); ++k) m.faces.push_back({int(idx[0]), int(idx[k]), int(idx[k + 1]), -1});
}

Mesh read_obj(const std::string& path) {
  std::ifstream in(path);
  require(bool(in), path, "cannot open");
  Mesh m;
  std::string line;
  std::vector<std::pair<long, std::vector<long>>> faces;
  while (std::getline(in, line)) {
    std::istringstream ls(line);
    std::string tag;
    ls >> tag;
    if (tag == "v") {
      Vec3d v;
      ls >> v.x >> v.y >> v.z;
      require(bool(ls), path, "malformed vertex line");
      m.vertices.push_back(v);
    } else if (tag == "f") {
      std::vector<long> idx;
      std::string tok;
      while (ls >> tok) idx.push_back(std::stol(tok.substr(0, tok.find('/'))) - 1);
      faces.emplace_back(0, idx);
    }
  }
  for (auto& f : faces) add_polygon(m, f.second, path);
  return m;
}

struct PlyProp {
  std::string name, type, count_type;  // count_type non-empty for lists
};

std::size_t type_size(const std::string& t, const std::string& where) {
  if (t == "char" || t == "uchar" || t == "int8" || t == "uint8") return 1;
  if (t == "short" || t == "ushort" || t == "int16" || t == "uint16") return 2;
  if (t == "int" || t == "uint" || t == "float" || t == "int32" || t == "uint32" || t == "float32") return 4;
  if (t == "double" || t == "float64") return 8;
  throw InputError(where + ": unknown PLY type '" + t + "'");
}

double read_binary(std::istream& in, const std::string& t, bool swap, const std::string& where) {
  unsigned char b[8];
  std::size_t n = type_size(t, where);
  in.read(reinterpret_cast<char*>(b), n);
  require(bool(in), where, "truncated PLY data");
  if (swap) std::reverse(b, b + n);
  if (t == "char" || t == "int8") return double(static_cast<signed char>(b[0]));
  if (t == "uchar" || t == "uint8") return double(b[0]);
  if (t == "short" || t == "int16") { std::int16_t v; std::memcpy(&v, b, 2); return v; }
  if (t == "ushort" || t == "uint16") { std::uint16_t v; std::memcpy(&v, b, 2); return v; }
  if (t == "int" || t == "int32") { std::int32_t v; std::memcpy(&v, b, 4); return v; }
  if (t == "uint" || t == "uint32") { std::uint32_t v; std::memcpy(&v, b, 4); return v; }
  if (t == "float" || t == "float32") { float v; std::memcpy(&v, b, 4); return v; }
  double v;
  std::memcpy(&v, b, 8);
  return v;
}

Mesh read_ply(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  require(bool(in), path, "cannot open");
  std::string line, format;
  std::getline(in, line);
  require(line.rfind("ply", 0) == 0, path, "not a PLY file");
  struct Element { std::string name; std::size_t count; std::vector<PlyProp> props; };
  std::vector<Element> elems;
  while (std::getline(in, line)) {
    if (!line.empty() && line.back() == '\r') line.pop_back();
    std::istringstream ls(line);
    std::string kw;
    ls >> kw;
    if (kw == "format") ls >> format;
    else if (kw == "element") { Element e; ls >> e.name >> e.count; elems.push_back(e); }
    else if (kw == "property") {
      require(!elems.empty(), path, "property before element");
      PlyProp p;
      ls >> p.type;
      if (p.type == "list") ls >> p.count_type >> p.type;
      ls >> p.name;
      elems.back().props.push_back(p);
    } else if (kw == "end_header") break;
  }
  require(format == "ascii" || format == "binary_little_endian" || format == "binary_big_endian", path,
          "unsupported PLY format '" + format + "'");
  const bool ascii = format == "ascii", swap = format == "binary_big_endian";
  Mesh m;
  auto next_value = [&](const std::string& t) -> double {
    if (!ascii) return read_binary(in, t, swap, path);
    double v;
    in >> v;
    require(bool(in), path, "truncated PLY data");
    return v;
  };
  std::vector<std::vector<long>> faces;
  for (const auto& e : elems) {
    for (std::size_t r = 0; r < e.count; ++r) {
      Vec3d v;
      std::vector<long> idx;
      for (const auto& p : e.props) {
        if (!p.count_type.empty()) {
          long n = long(next_value(p.count_type));
          std::vector<long> vals(n);
          for (long k = 0; k < n; ++k) vals[k] = long(next_value(p.type));
          if (p.name == "vertex_indices" || p.name == "vertex_index") idx = vals;
          continue;
        }
        double x = next_value(p.type);
        if (p.name == "x") v.x = x;
        if (p.name == "y") v.y = x;
        if (p.name == "z") v.z = x;
      }
      if (e.name == "vertex") m.vertices.push_back(v);
      if (e.name == "face") faces.push_back(idx);
    }
  }
  for (auto& f : faces) add_polygon(m, f, path);
  return m;
}

}  // namespace

void write_mesh(const Mesh& m, const std::string& path, const MeshWriteOptions& o) {
  const std::string ext = path_extension(path);
  require(ext == ".ply" || ext == ".obj", path, "unsupported mesh format '" + ext + "' (use .ply or .obj)");
  AtomicPath ap(path);
  {
    std::ofstream os(ap.temp(), std::ios::binary);
    if (!os) throw Error(path + ": cannot write");
    if (ext == ".ply") write_ply(m, os, o);
    else write_obj(m, os, o);
    os.flush();
    if (!os) throw Error(path + ": write failed");
  }
  ap.commit();
}

Mesh read_mesh(const std::string& path) {
  const std::string ext = path_extension(path);
  if (ext == ".ply") return read_ply(path);
  if (ext == ".obj") return read_obj(path);
  throw InputError(path + ": unsupported mesh format '" + ext + "' (use .ply or .obj)");
}

}  // namespace hpv::ldi

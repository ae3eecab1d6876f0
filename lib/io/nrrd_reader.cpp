// NRRD (.nrrd attached or detached, .nhdr detached), after
// http://teem.sourceforge.net/nrrd/format.html. A strict subset: 3-D scalar volumes, encodings
// raw and gzip, one data file. Fields that would change how the data is laid out but are not
// supported are refused with their line; descriptive fields (content, kinds, labels, units,
// min/max, ...) and unknown fields are ignored, as the format asks of readers.
#include <cerrno>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <fstream>
#include <map>
#include <sstream>
#include <vector>

#include "core/error.h"
#include "io/atomic_file.h"
#include "io/raw_reader.h"
#include "io/volume_io.h"

namespace hpv {
namespace {

using rawio::Sample;

struct Field {
  std::string name;   // as written, for messages
  std::string value;  // trimmed
  int line = 0;
};

struct Header {
  std::map<std::string, Field> fields;  // by canonical name: lower case, no spaces
  bool blank_line = false;              // the header ended with an empty line
  std::uint64_t data_offset = 0;        // first byte after that line (attached data)
};

struct Layout {
  Sample type = Sample::U8;
  std::array<long long, 3> sizes{};
  Vec3d spacing{1, 1, 1};
  Vec3d first_centre{0, 0, 0};  // 'space origin': the centre of the first sample
  bool big_endian = false;
  bool gzip = false;
  std::string data_path;
  std::uint64_t offset = 0;  // where the (compressed) data starts in data_path
  std::uint64_t line_skip = 0, byte_skip = 0;
};

std::string trim(const std::string& s) {
  auto b = s.find_first_not_of(" \t");
  auto e = s.find_last_not_of(" \t");
  return b == std::string::npos ? std::string() : s.substr(b, e - b + 1);
}

// Field names have spaced and unspaced spellings ("data file", "datafile"): compare without.
std::string canonical(const std::string& name) {
  std::string out;
  for (char c : name)
    if (c != ' ') out += char(std::tolower(static_cast<unsigned char>(c)));
  return out;
}

// A header line quoted in a message: shortened, with control bytes shown as '?'.
std::string quote_line(const std::string& line) {
  std::string s = line.size() > 80 ? line.substr(0, 80) + "..." : line;
  for (auto& c : s)
    if (static_cast<unsigned char>(c) < 0x20 || static_cast<unsigned char>(c) >= 0x7f) c = '?';
  return "'" + s + "'";
}

[[noreturn]] void bad_line(const std::string& path, int line, const std::string& what) {
  throw InputError(path + ": line " + std::to_string(line) + ": " + what);
}

[[noreturn]] void bad_value(const std::string& path, const Field& f, const std::string& expected) {
  bad_line(path, f.line, "bad '" + f.name + "' value " + quote_line(f.value) + " (expected " + expected + ")");
}

Header read_header(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  require(bool(in), path, "cannot open");
  std::string line;
  std::getline(in, line);
  if (!line.empty() && line.back() == '\r') line.pop_back();
  const bool magic = line.size() == 8 && line.compare(0, 7, "NRRD000") == 0 && line[7] >= '1' && line[7] <= '5';
  require(magic, path, "not a NRRD file (the first line must be NRRD0001 .. NRRD0005)");
  Header h;
  std::uint64_t header_bytes = line.size() + 1;
  for (int n = 2; std::getline(in, line); ++n) {
    header_bytes += line.size() + 1;
    // Attached binary data without the blank line would otherwise be parsed as header.
    require(header_bytes < (1u << 20), path, "header longer than 1 MiB (is the blank line before the data missing?)");
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.empty()) {
      h.blank_line = true;
      h.data_offset = std::uint64_t(in.tellg());
      break;
    }
    if (line[0] == '#') continue;
    auto colon = line.find(": ");
    auto kv = line.find(":=");
    if (kv != std::string::npos && (colon == std::string::npos || kv < colon)) continue;  // key/value pair
    if (colon == std::string::npos) bad_line(path, n, "not a 'field: value' line: " + quote_line(line));
    Field f{trim(line.substr(0, colon)), trim(line.substr(colon + 2)), n};
    std::string key = canonical(f.name);
    auto [it, fresh] = h.fields.emplace(key, f);
    if (!fresh) bad_line(path, n, "field '" + f.name + "' repeats line " + std::to_string(it->second.line));
  }
  return h;
}

const Field* find(const Header& h, const char* key) {
  auto it = h.fields.find(key);
  return it == h.fields.end() ? nullptr : &it->second;
}

const Field& need(const Header& h, const char* key, const char* display, const std::string& path) {
  const Field* f = find(h, key);
  require(f != nullptr, path, std::string("missing required field '") + display + "'");
  return *f;
}

std::vector<std::string> words(const std::string& s) {
  std::istringstream in(s);
  std::vector<std::string> out;
  for (std::string w; in >> w;) out.push_back(w);
  return out;
}

bool parse_int(const std::string& s, long long& out) {
  char* end = nullptr;
  errno = 0;
  out = std::strtoll(s.c_str(), &end, 10);
  return !s.empty() && *end == '\0' && errno == 0;
}

bool parse_double(const std::string& s, double& out) {
  char* end = nullptr;
  out = std::strtod(s.c_str(), &end);
  return !s.empty() && *end == '\0';
}

Sample parse_type(const std::string& path, const Field& f) {
  // Every spelling the format allows, normalised to single spaces.
  static const std::map<std::string, Sample> kTypes = {
      {"signed char", Sample::I8}, {"char", Sample::I8}, {"int8", Sample::I8}, {"int8_t", Sample::I8},
      {"uchar", Sample::U8}, {"unsigned char", Sample::U8}, {"uint8", Sample::U8}, {"uint8_t", Sample::U8},
      {"short", Sample::I16}, {"short int", Sample::I16}, {"signed short", Sample::I16},
      {"signed short int", Sample::I16}, {"int16", Sample::I16}, {"int16_t", Sample::I16},
      {"ushort", Sample::U16}, {"unsigned short", Sample::U16}, {"unsigned short int", Sample::U16},
      {"uint16", Sample::U16}, {"uint16_t", Sample::U16},
      {"int", Sample::I32}, {"signed int", Sample::I32}, {"int32", Sample::I32}, {"int32_t", Sample::I32},
      {"uint", Sample::U32}, {"unsigned int", Sample::U32}, {"uint32", Sample::U32}, {"uint32_t", Sample::U32},
      {"longlong", Sample::I64}, {"long long", Sample::I64}, {"long long int", Sample::I64},
      {"signed long long", Sample::I64}, {"signed long long int", Sample::I64}, {"int64", Sample::I64},
      {"int64_t", Sample::I64},
      {"ulonglong", Sample::U64}, {"unsigned long long", Sample::U64}, {"unsigned long long int", Sample::U64},
      {"uint64", Sample::U64}, {"uint64_t", Sample::U64},
      {"float", Sample::F32}, {"double", Sample::F64}};
  std::string norm;
  for (const auto& w : words(f.value)) norm += (norm.empty() ? "" : " ") + w;
  auto it = kTypes.find(norm);
  if (it == kTypes.end())
    bad_line(path, f.line, "type " + quote_line(f.value) + " is not supported (supported: uchar, char, short, "
                                                        "ushort, int, uint, longlong, ulonglong, float, double)");
  return it->second;
}

// "(x,y,z)" -> the vector; false if malformed.
bool parse_vector(const std::string& s, Vec3d& v) {
  if (s.size() < 2 || s.front() != '(' || s.back() != ')') return false;
  std::string inner = s.substr(1, s.size() - 2);
  std::vector<std::string> parts;
  std::stringstream ss(inner);
  for (std::string p; std::getline(ss, p, ',');) parts.push_back(trim(p));
  if (parts.size() != 3) return false;
  for (int a = 0; a < 3; ++a)
    if (!parse_double(parts[a], v[a]) || !std::isfinite(v[a])) return false;
  return true;
}

// 'space directions' vectors are written without spaces inside the parentheses, but be lenient.
std::vector<std::string> vector_words(const std::string& s) {
  std::vector<std::string> out;
  std::string cur;
  int depth = 0;
  for (char c : s) {
    if (c == '(') ++depth;
    if (c == ')') --depth;
    if ((c == ' ' || c == '\t') && depth == 0) {
      if (!cur.empty()) out.push_back(cur);
      cur.clear();
    } else if (c != ' ' && c != '\t') {
      cur += c;
    }
  }
  if (!cur.empty()) out.push_back(cur);
  return out;
}

void parse_geometry(const Header& h, const std::string& path, Layout& l) {
  const Field* spacings = find(h, "spacings");
  const Field* dirs = find(h, "spacedirections");
  if (spacings && dirs)
    bad_line(path, dirs->line, "both 'spacings' (line " + std::to_string(spacings->line) +
                                   ") and 'space directions' are given");
  if (spacings) {
    auto w = words(spacings->value);
    if (w.size() != 3) bad_value(path, *spacings, "3 numbers");
    for (int a = 0; a < 3; ++a) {
      double x;
      if (!parse_double(w[a], x)) bad_value(path, *spacings, "3 numbers");
      if (std::isnan(x)) continue;  // "nan": unknown spacing, keep 1
      if (!std::isfinite(x) || x <= 0) bad_value(path, *spacings, "3 positive numbers");
      l.spacing[a] = x;
    }
  }
  if (dirs) {
    // The grid is treated as axis-aligned: spacing = the direction vectors' lengths, and the
    // orientation (oblique, flipped) is dropped.
    auto w = vector_words(dirs->value);
    if (w.size() != 3) bad_value(path, *dirs, "3 vectors (x,y,z)");
    for (int a = 0; a < 3; ++a) {
      Vec3d d;
      if (w[a] == "none") bad_line(path, dirs->line, "axis " + std::to_string(a) + " has no space direction");
      if (!parse_vector(w[a], d) || length(d) <= 0) bad_value(path, *dirs, "3 non-zero vectors (x,y,z)");
      l.spacing[a] = length(d);
    }
  }
  if (const Field* o = find(h, "spaceorigin"))
    if (!parse_vector(o->value, l.first_centre)) bad_value(path, *o, "a vector (x,y,z)");
}

void parse_encoding(const Header& h, const std::string& path, Layout& l) {
  const Field& e = need(h, "encoding", "encoding", path);
  if (e.value == "raw") return;
  if (e.value == "gzip" || e.value == "gz") {
    l.gzip = true;
    return;
  }
  for (const char* known : {"ascii", "text", "txt", "hex", "bzip2", "bz2", "zrle"})
    if (e.value == known)
      bad_line(path, e.line, "encoding '" + e.value + "' is not supported (supported: raw, gzip)");
  bad_value(path, e, "raw or gzip");
}

std::uint64_t parse_skip(const Header& h, const char* key, const std::string& path) {
  const Field* f = find(h, key);
  if (!f) return 0;
  long long v;
  if (!parse_int(f->value, v)) bad_value(path, *f, "an integer >= 0");
  if (v == -1 && std::string(key) == "byteskip")
    bad_line(path, f->line, "byte skip -1 (data at the end of the file) is not supported");
  if (v < 0) bad_value(path, *f, "an integer >= 0");
  return std::uint64_t(v);
}

std::string directory_of(const std::string& path) {
  auto slash = path.find_last_of('/');
  return slash == std::string::npos ? std::string() : path.substr(0, slash + 1);
}

void parse_data_location(const Header& h, const std::string& path, Layout& l) {
  const Field* df = find(h, "datafile");
  if (!df) {
    require(path_extension(path) != ".nhdr", path, "detached header (.nhdr) without a 'data file' field");
    require(h.blank_line, path, "the header is not followed by a blank line and data, and names no 'data file'");
    l.data_path = path;
    l.offset = h.data_offset;
    return;
  }
  // Multi-file forms: "LIST" (names follow the header) or "<format> <min> <max> <step> [<dim>]".
  auto w = words(df->value);
  long long dummy;
  bool numeric_tail = w.size() >= 4 && parse_int(w[1], dummy) && parse_int(w[2], dummy) && parse_int(w[3], dummy);
  if (df->value == "LIST" || numeric_tail)
    bad_line(path, df->line, "multi-file 'data file' forms are not supported (one data file only)");
  require(!df->value.empty(), path, "line " + std::to_string(df->line) + ": empty 'data file'");
  l.data_path = df->value[0] == '/' ? df->value : directory_of(path) + df->value;
}

Layout parse_layout(const Header& h, const std::string& path) {
  Layout l;
  const Field& dim = need(h, "dimension", "dimension", path);
  long long d;
  if (!parse_int(dim.value, d)) bad_value(path, dim, "an integer");
  if (d != 3) bad_line(path, dim.line, "dimension " + dim.value + " is not supported (only 3-D volumes)");
  l.type = parse_type(path, need(h, "type", "type", path));
  const Field& sizes = need(h, "sizes", "sizes", path);
  auto w = words(sizes.value);
  if (w.size() != 3) bad_value(path, sizes, "3 positive integers");
  for (int a = 0; a < 3; ++a)
    if (!parse_int(w[a], l.sizes[a]) || l.sizes[a] < 1 || l.sizes[a] > INT32_MAX)
      bad_value(path, sizes, "3 positive integers");
  if (const Field* kinds = find(h, "kinds")) {
    // A non-spatial axis (e.g. 'RGB-color') would make this a 2-D image of vectors.
    for (const auto& k : words(kinds->value))
      if (k != "domain" && k != "space" && k != "none" && k != "???")
        bad_line(path, kinds->line, "axis kind '" + k + "' is not supported (only scalar volumes: domain/space)");
  }
  parse_geometry(h, path, l);
  parse_encoding(h, path, l);
  if (rawio::sample_size(l.type) > 1) {
    const Field& e = need(h, "endian", "endian", path);
    if (e.value != "little" && e.value != "big") bad_value(path, e, "little or big");
    l.big_endian = e.value == "big";
  }
  l.byte_skip = parse_skip(h, "byteskip", path);
  l.line_skip = parse_skip(h, "lineskip", path);
  parse_data_location(h, path, l);
  return l;
}

// 'line skip' counts lines of the (still compressed) data file from where the data starts.
std::uint64_t skip_lines(const Layout& l, const std::string& where) {
  if (l.line_skip == 0) return l.offset;
  std::ifstream in(l.data_path, std::ios::binary);
  require(bool(in), where, "cannot open");
  in.seekg(std::streamoff(l.offset));
  std::string line;
  for (std::uint64_t i = 0; i < l.line_skip; ++i)
    require(bool(std::getline(in, line)), where,
            "line skip " + std::to_string(l.line_skip) + " goes past the end of the data file");
  return std::uint64_t(in.tellg());
}

}  // namespace

AnyVolume read_nrrd(const std::string& path) {
  Header h = read_header(path);
  Layout l = parse_layout(h, path);
  const std::string where = l.data_path == path ? path : path + ": data file '" + l.data_path + "'";
  Grid g;
  for (int a = 0; a < 3; ++a) g.dims[a] = int(l.sizes[a]);
  g.spacing = l.spacing;
  // 'space origin' is the first sample's centre; our origin is the corner half a voxel before.
  if (find(h, "spaceorigin")) g.origin = l.first_centre - 0.5 * l.spacing;
  const std::uint64_t start = skip_lines(l, where);
  return l.gzip ? rawio::read_gzip_samples(l.data_path, start, l.byte_skip, l.type, l.big_endian, g, where)
                : rawio::read_raw_samples(l.data_path, start + l.byte_skip, l.type, l.big_endian, g, where);
}

}  // namespace hpv

// Spec parser and dispatcher of the synthetic data sets. The data sets themselves live one per
// file and describe their keys (defaults, ranges) in a DataSet, so the parser validates every
// value generically and the help text cannot drift from what is accepted.
#include "synthetic.h"

#include <charconv>
#include <cmath>
#include <limits>
#include <set>

#include "core/error.h"

namespace hpv {
namespace synthetic {

Key size_key(int default_n) {
  return {"n", double(default_n), true, 2, false, 2048, "voxels per axis"};
}

Grid cube_grid(int n, double half_extent) {
  Grid g;
  g.dims = {n, n, n};
  double s = 2 * half_extent / n;
  g.spacing = {s, s, s};
  g.origin = {-half_extent, -half_extent, -half_extent};
  return g;
}

}  // namespace synthetic

namespace {

using synthetic::Args;
using synthetic::DataSet;
using synthetic::Key;

const std::vector<DataSet>& data_sets() {
  static const std::vector<DataSet> sets = {
      synthetic::marschner_lobb_data_set(), synthetic::hydrogen_data_set(),
      synthetic::shepp_logan_data_set(), synthetic::sphere_data_set(), synthetic::slab_data_set()};
  return sets;
}

// Shortest round-trip form of a number for messages and help ("0.25", "128", "inf").
std::string number_text(double x) {
  char buf[64];
  auto res = std::to_chars(buf, buf + sizeof buf, x);
  return std::string(buf, res.ptr);
}

std::string join(const std::vector<std::string>& items) {
  std::string s;
  for (const std::string& it : items) s += (s.empty() ? "" : ", ") + it;
  return s;
}

std::vector<std::string> key_names(const std::vector<Key>& keys) {
  std::vector<std::string> names;
  for (const Key& k : keys) names.push_back(k.name);
  return names;
}

// What a key accepts, in words: "an integer in [2, 2048]", "a number > 0", ...
std::string rule_text(const Key& k) {
  std::string what = k.integer ? "an integer" : "a number";
  bool has_min = std::isfinite(k.min), has_max = std::isfinite(k.max);
  if (has_min && has_max)
    return what + " in " + (k.min_exclusive ? "(" : "[") + number_text(k.min) + ", " +
           number_text(k.max) + "]";
  if (has_min) return what + (k.min_exclusive ? " > " : " >= ") + number_text(k.min);
  if (has_max) return what + " <= " + number_text(k.max);
  return "a finite number";
}

// Parses the whole of `text` as a finite number in the C locale (from_chars ignores the global
// locale, so "0.5" never turns into 0 under a comma-decimal locale).
bool parse_number(const std::string& text, double* out) {
  if (text.empty()) return false;
  const char* first = text.data();
  const char* last = first + text.size();
  auto res = std::from_chars(first, last, *out);
  return res.ec == std::errc() && res.ptr == last && std::isfinite(*out);
}

bool accepts(const Key& k, double x) {
  if (k.integer && x != std::floor(x)) return false;
  if (k.min_exclusive ? !(x > k.min) : !(x >= k.min)) return false;
  return x <= k.max;
}

const DataSet& find_data_set(const std::string& name, const std::string& where) {
  for (const DataSet& d : data_sets())
    if (d.name == name) return d;
  throw InputError(where + ": unknown synthetic data set '" + name + "' (valid: " +
                   join(synthetic_names()) + ")");
}

const Key& find_key(const std::string& set, const std::vector<Key>& keys, const std::string& name,
                    const std::string& where) {
  for (const Key& k : keys)
    if (k.name == name) return k;
  throw InputError(where + ": unknown key '" + name + "' for " + set + " (valid keys: " + join(key_names(keys)) +
                   ")");
}

}  // namespace

namespace synthetic {

// Parses the query "key=value&key=value" against the keys of data set `set`; defaults fill the rest.
Args parse_query(const std::string& set, const std::vector<Key>& keys, const std::string& query,
                 const std::string& where) {
  Args args;
  std::set<std::string> seen;
  std::size_t pos = 0;
  while (!query.empty() && pos <= query.size()) {
    std::size_t amp = query.find('&', pos);
    std::string item = query.substr(pos, amp == std::string::npos ? std::string::npos : amp - pos);
    pos = amp == std::string::npos ? query.size() + 1 : amp + 1;
    std::size_t eq = item.find('=');
    require(eq != std::string::npos && eq > 0, where,
            "expected key=value, got '" + item + "' (valid keys for " + set + ": " + join(key_names(keys)) + ")");
    std::string name = item.substr(0, eq), text = item.substr(eq + 1);
    const Key& key = find_key(set, keys, name, where);
    require(seen.insert(name).second, where, "key '" + name + "' given twice");
    double x = 0;
    require(parse_number(text, &x), where,
            name + "='" + text + "' is not a finite number (" + name + ", " + key.meaning +
                ", must be " + rule_text(key) + ")");
    require(accepts(key, x), where,
            name + "=" + text + ": " + name + " must be " + rule_text(key) + " (" + key.meaning + ")");
    args[name] = x;
  }
  for (const Key& k : keys) args.emplace(k.name, k.default_value);
  return args;
}

}  // namespace synthetic

namespace {
using synthetic::parse_query;
}  // namespace

AnyVolume make_synthetic(const std::string& spec) {
  const std::string where = "synthetic:" + spec;
  std::size_t q = spec.find('?');
  std::string name = spec.substr(0, q);
  std::string query = q == std::string::npos ? std::string() : spec.substr(q + 1);
  const DataSet& d = find_data_set(name, where);
  Args args = parse_query(d.name, d.keys, query, where);
  Volume<float> v;
  try {
    v = d.make(args);
  } catch (const InputError& e) {  // a maker's own check (e.g. underflow): name the spec
    throw InputError(where + ": " + e.what());
  }
  finalize_volume(v, where);
  return v;
}

std::vector<std::string> synthetic_names() {
  std::vector<std::string> names;
  for (const DataSet& d : data_sets()) names.push_back(d.name);
  return names;
}

std::string synthetic_help() {
  std::string s;
  for (const DataSet& d : data_sets()) {
    std::string keys;
    for (const Key& k : d.keys) keys += (keys.empty() ? "" : "&") + k.name + "=" + number_text(k.default_value);
    s += "synthetic:" + d.name + "?" + keys + "  " + d.summary + "\n";
  }
  return s;
}

}  // namespace hpv

// JSON documents (stats, sidecars) written atomically: temporary name + rename.
#pragma once
#include <nlohmann/json.hpp>
#include <string>

namespace hpv {

void write_json_file(const std::string& path, const nlohmann::json& j);

}  // namespace hpv

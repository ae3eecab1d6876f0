// The reader options every tool that loads a volume offers (ReaderOptions in io/volume_io.h).
#pragma once
#include <nlohmann/json.hpp>
#include <CLI/CLI.hpp>

#include "io/volume_io.h"

namespace hpv {

// Adds --dims WxHxD, --dtype u8|i16|u16|f32, --endian little|big, --spacing x,y,z and
// --grid NAME. Malformed values fail CLI11 validation (a CLI::ValidationError at parse time).
// The reader options that were given, for an artifact's parameters.
nlohmann::json reader_options_json(const ReaderOptions& r);

void add_reader_options(CLI::App& app, ReaderOptions& opt);

}  // namespace hpv

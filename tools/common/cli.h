// Shared plumbing of the command-line tools: exit codes, stats files, peak memory.
#pragma once
#include <CLI/CLI.hpp>
#include <functional>
#include <nlohmann/json.hpp>
#include <string>

#include "io/json_file.h"  // write_json_file, for the tools' --stats

namespace hpv {

// Runs body() and maps failures to the documented exit codes: 0 success; 2 bad usage or bad
// input (CLI11 parse errors, hpv::InputError); 1 anything else. Messages go to stderr as
// "<tool>: error: <message>".
int run_tool(const char* tool, const std::function<int()>& body);

// Adds --version: "<tool> (hpvkit X.Y.Z) features: ...".
void add_version_flag(CLI::App& app, const char* tool);

// Parses with CLI11; on --help prints and exits 0, on a parse error throws InputError.
void parse_cli(CLI::App& app, int argc, char** argv);

// Peak resident set size of this process in bytes.
std::uint64_t peak_rss_bytes();

// Current resident set size (from /proc/self/statm): measured at start-up it is the cost of
// code and libraries, which the benchmarks subtract from the peak to get the data's share.
std::uint64_t current_rss_bytes();


// "WxH" -> (w, h); throws InputError naming the option.
void parse_size(const std::string& s, const std::string& option, int* w, int* h);

}  // namespace hpv

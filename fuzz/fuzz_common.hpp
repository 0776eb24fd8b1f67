// What every fuzz harness shares (docs/robustness.md). A harness feeds one input to one reader and
// holds the readers' contract: a file is either read or refused with io::InputError. Anything else
// (another exception, a crash, a sanitizer report, a hang) is a bug; libFuzzer, or the replay
// driver that runs the kept inputs as tests, stops on it.
#pragma once
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>

namespace phrenic::fuzz {

// The input written to `name` in this process's own folder (created once, under TMPDIR), which
// holds links to the samples, so that a scene or case may name them. Returns the file's path.
std::string input_file(const std::uint8_t* data, std::size_t size, const std::string& name);

// The folder input_file() writes into.
const std::string& work_folder();

// Stops the program with a message: a harness's own check failed (a round trip that changed a
// value). libFuzzer keeps the input as a crash.
[[noreturn]] void violated(const std::string& what);

}  // namespace phrenic::fuzz

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size);

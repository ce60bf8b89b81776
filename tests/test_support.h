// Helpers shared by the tests: temporary folders, where the shared real data and the built
// commands are, and running a command.
#pragma once

#include <filesystem>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "image/image.h"
#include "data/level_store.h"
#include "model/directions.h"
#include "texture_map/texture_map.h"
#include "vk/vulkan.h"

namespace btf::test {

// The shared real captures: $BTF_SHARED_DATA, else ../shared/data beside the checkout.
std::filesystem::path shared_data_dir();
// The shared scripts (../shared/tools beside the checkout, or $BTF_SHARED_TOOLS).
std::filesystem::path shared_tools_dir();
// Where the built btf-* commands are.
std::filesystem::path cli_dir();

// A fresh, empty folder under the system's temporary folder, removed with everything in it.
class TempDir {
public:
    TempDir();
    ~TempDir();
    TempDir(const TempDir&) = delete;
    TempDir& operator=(const TempDir&) = delete;
    const std::filesystem::path& path() const { return path_; }
    std::filesystem::path operator/(const std::string& name) const { return path_ / name; }

private:
    std::filesystem::path path_;
};

struct CommandResult {
    int exit_code = -1;
    std::string output;  // stdout and stderr together
};
// Runs a shell command line, capturing its output.
CommandResult run_command(const std::string& command_line);

// A btf-synth preset of size x size texels rendered under the 81 Bonn lights and every
// view_step-th Bonn view, its level store (tiles of `tile` texels), and a Vulkan context with
// validation on: the fixture of the fitting tests.
struct SyntheticFit {
    TempDir dir;
    vk::Context ctx;
    std::optional<LevelStore> store;
    SyntheticFit(const std::string& preset, uint32_t size, std::size_t view_step, uint32_t tile = 32);
};

// Fits the store with J = 8 (60 + 60 iterations) as optimal K = 3, halfway K = 3 and optimal K = 1,
// prints the RMS per level with the ratios, and expects optimal no worse than halfway at the coarsest
// level (its long fit starts from the halfway angles, and halfway's own root is one of the warm-up's
// candidates) and to stay within 3% of it
// at every level, and K = 3 to beat K = 1 by at least the factor k1_margin at every level. Why not
// "optimal lower everywhere": below the coarsest level each texel takes a few dozen local steps from
// its parent, and on some presets (weave: -2% at 8x8) the extra freedom converges no further in
// them; docs/RESULTS.md has the gap on larger data.
void expect_optimal_keeps_up_with_halfway_and_beats_one_mode(const vk::Context& ctx, const LevelStore& store,
                                                             const std::string& label, double k1_margin = 1.0);

// The message of the btf::Error that f throws, or "(no btf::Error thrown)".
std::string error_of(const std::function<void()>& f);

// Writes bytes to a file (for fixtures: corrupt files, manifests).
void write_file(const std::filesystem::path& file, const std::string& bytes);

// Writes a small Bonn-layout dataset: one image per (view, light) pair of the angle lists, named by
// bonn_image_path, with value(x, y, c, sample) for its pixels. Returns the files written, in sample order.
std::vector<std::filesystem::path> write_bonn_dataset(
    const std::filesystem::path& dir, const std::vector<Angles>& lights, const std::vector<Angles>& views,
    uint32_t width, uint32_t height, PixelFormat format,
    const std::function<float(uint32_t x, uint32_t y, uint32_t c, std::size_t sample)>& value);

// A smooth, sample-dependent test pattern in [0, 1].
float test_pattern(uint32_t x, uint32_t y, uint32_t c, std::size_t sample);

// Zips a folder's files (relative names) into a new archive.
void zip_folder(const std::filesystem::path& dir, const std::filesystem::path& archive);

// A Python interpreter with numpy and Pillow for the shared decoder: $BTF_PYTHON, else /usr/bin/python3.
std::string python_with_numpy();

// Texture maps (btf-texture's index maps, texture_map/texture_map.h) of an exemplar_width x
// exemplar_height model: `copies_x` x `copies_y` copies of the exemplar as it is (what --repeat
// shows), or width x height texels each naming a random exemplar texel (deterministic for a seed).
TextureMap identity_map(uint32_t exemplar_width, uint32_t exemplar_height, uint32_t copies_x, uint32_t copies_y);
TextureMap scrambled_map(uint32_t exemplar_width, uint32_t exemplar_height, uint32_t width, uint32_t height, uint32_t seed);

}  // namespace btf::test

// Skips the current test, saying why, when the shared data folder `sub` (e.g. "diligent-ball") is absent.
#define BTF_REQUIRE_SHARED_DATA(sub)                                                                  \
    do {                                                                                              \
        const auto btf_shared_path_ = ::btf::test::shared_data_dir() / (sub);                        \
        if (!std::filesystem::exists(btf_shared_path_))                                               \
            GTEST_SKIP() << "shared data " << btf_shared_path_                                        \
                         << " is absent (set BTF_SHARED_DATA to the shared data folder to run this)"; \
    } while (0)
